"""The generated tables of README.md and docs/*.md, and the committed results they come from.

A generated table sits between two marker comments::

    <!-- table: NAME (generated from SOURCES by `python tests/test_docs.py`) -->
    | ... |
    <!-- /table -->

``TABLES[NAME]`` makes it from committed outputs only: the golden outputs
(``tests/golden/*.json``, written by ``tools/golden.py``), the benchmarks' JSON
(``benchmarks/*.json``) and ``docs/results/*.json``, the recorded outputs of the docs' own
commands (:data:`RECORDS`, written by ``python tests/test_docs.py --record NAME``).
``python tests/test_docs.py`` rewrites every marked table (and its marker line) from them;
``tests/test_docs.py`` fails when one differs. The README's results table keeps its own
markers (``<!-- results-table ... -->``), with the same rule.

A table of figures that cannot be regenerated from committed outputs (timings, ad hoc
experiments) carries, just above it, a line "measured on DATE at commit SHA by COMMAND".
"""

from __future__ import annotations

import datetime
import json
import math
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
from collections.abc import Callable
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "golden"
BENCH = ROOT / "benchmarks"
RESULTS = ROOT / "docs" / "results"
REFRESH = "`python tests/test_docs.py`"

#: <!-- table: NAME ... --> BODY <!-- /table -->, and the README's own results-table markers.
BLOCK = re.compile(
    r"^(?P<open><!-- (?:table: (?P<name>[\w-]+)|(?P<legacy>results-table))\b[^\n]*-->)\n"
    r"(?P<body>.*?)^<!-- /(?:table|results-table) -->$",
    re.M | re.S,
)

# --- sources -----------------------------------------------------------------------------------


@cache
def golden(name: str) -> dict:
    """tests/golden/NAME.json, without its trajectory arrays."""
    data = json.loads((GOLDEN / f"{name}.json").read_text())
    return {k: v for k, v in data.items() if k not in ("t", "q", "dq", "ddq", "u", "grf")}


@cache
def bench(name: str) -> dict:
    return json.loads((BENCH / f"{name}.json").read_text())


@cache
def results(name: str) -> dict:
    return json.loads((RESULTS / f"{name}.json").read_text())


def golden_commands() -> dict[str, list[str]]:
    """tools/golden.py's COMMANDS: name -> rabbit-pin arguments."""
    text = (ROOT / "tools" / "golden.py").read_text()
    body = re.search(r"^COMMANDS = (\{.*?^\})", text, re.M | re.S).group(1)
    return eval(body, {})  # a literal dict of lists of strings, in our own repository


# --- formatting --------------------------------------------------------------------------------


def md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def small(x: float, fixed: str = ".3f") -> str:
    """``x`` in fixed notation, or as ``1.2e-13`` when it is below 1e-3 (and not 0)."""
    return f"{x:.1e}" if x != 0 and abs(x) < 1e-3 else format(x, fixed)


def joints(values, fmt: str = ".1f") -> str:
    return ", ".join(format(v, fmt) for v in values)


def command(words: list[str]) -> str:
    return "`rabbit-pin " + " ".join(words) + "`"


def caption(text: str) -> str:
    return f"\n\n*{text}*"


def measured(name: str) -> str:
    """Where a docs/results file comes from: its date, commit and the command that writes it."""
    r = results(name)
    return (
        f"From `docs/results/{name}.json`: the commands above, run on {r['measured_on']} at "
        f"commit {r['commit']} (`python tests/test_docs.py --record {name}` runs them again)."
    )


# --- solutions ---------------------------------------------------------------------------------


def chosen(starts: list[dict]) -> dict | None:
    """The multi-start's chosen start: cheapest feasible by (cost to 1e-6, index)."""
    good = [s for s in starts if s.get("feasible")]
    return min(good, key=lambda s: (round(s["cost"], 6), s["start"])) if good else None


def iterations_cell(d: dict) -> str:
    """A solve's iterations as its path ran: the chosen start's SLSQP + the certificate, or
    the rounds (SLSQP phase rounds of an exact step, trust-constr's own rounds)."""
    solver = d["solver"]
    rounds = [r["iterations"] for r in solver.get("rounds", [])]
    best = None if "seed_cost" in solver else chosen(solver.get("starts", []))
    if best is not None and rounds:
        return f"{best['iterations']} + {sum(rounds)} (chosen start + certificate)"
    if best is not None:
        return f"{best['iterations']} (chosen start, SLSQP)"
    kind = "SLSQP rounds" if solver["method"] == "SLSQP" else "rounds"
    return " + ".join(map(str, rounds)) + f" ({kind})"


def starts_cell(d: dict) -> str:
    """Each start's J, feasibility and SLSQP iterations; the chosen one in bold."""
    best = chosen(d["solver"]["starts"])
    cells = []
    for s in d["solver"]["starts"]:
        j = f"{s['cost']:.2f}"
        j = f"**{j}**" if s is best else j
        cells.append(f"{j}{'' if s['feasible'] else ' infeasible'} ({s['iterations']})")
    return ", ".join(cells)


# --- README: the results table (its own markers) ----------------------------------------------

CASES = ("climb", "descend", "walk")
#: What the paper says about its climb, per row.
PAPER = {
    "cost": "not given",
    "max_abs_u": '"good margin" from 150',
    "max_abs_dq": '"far from" 10',
    "max_friction": "0.69",
    "min_fz": "—",
    "max_abs_tau_v": '"very well satisfied"',
    "min_clearance": "touches nothing",
    "boundary_error": "—",
    "periodicity_residual": "not discussed",
    "iterations": "—",
}
#: key -> (row label, format)
ROWS = {
    "cost": ("cost J = ∫Σu² dt [N²·m²·s]", "{:.2f}"),
    "max_abs_u": ("max \\|u\\| (stance knee, stance hip, swing hip, swing knee) [N·m]", "{:.1f}"),
    "max_abs_dq": ("max \\|dq\\| [rad/s]", "{:.2f}"),
    "max_friction": ("max required friction \\|F_x\\|/F_z", "{:.3f}"),
    "min_fz": ("min F_z [N]", "{:.1f}"),
    "max_abs_tau_v": ("max \\|tau_v\\| on the dense grid [N·m]", "{:.3f}"),
    "min_clearance": ("min swing-tibia clearance [m]", "{:.4f}"),
    "boundary_error": ("boundary error [rad]", "{:.0f}"),
    "periodicity_residual": ("periodicity \\|dq(0) − dq⁺\\| [rad/s] (not required here)", "{:.2f}"),
    "iterations": ("iterations / dense-grid rounds", "{:d}"),
}
HEADER = "| metric | climb (+20 cm) | descent (−20 cm) | level | paper (climb) |"


def _values(case: str, key: str) -> list:
    d = golden(case)
    if key == "cost":
        return [d["cost"]]
    if key == "iterations":
        return [d["iterations"], len(d["solver"]["rounds"])]
    v = d["metrics"][key]
    return list(v) if isinstance(v, list) else [v]


def results_table() -> str:
    """The README's results table, from tests/golden/{climb,descend,walk}.json."""
    lines = [HEADER, "|---|---|---|---|---|"]
    for key, (label, fmt) in ROWS.items():
        cells = []
        for case in CASES:
            vals = _values(case, key)
            if key == "iterations":
                cells.append(f"{vals[0]} / {vals[1]}")
            else:
                cells.append(", ".join(fmt.format(v) for v in vals))
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {PAPER[key]} |")
    return "\n".join(lines)


# --- paper-climb.md ----------------------------------------------------------------------------


def calibration_table() -> str:
    """The calibration at the 41 samples and on the dense grid (tests/golden/calibration*)."""
    cmds = golden_commands()
    cols = [golden("calibration"), golden("calibration_dense")]
    m = [d["metrics"] for d in cols]
    rows = [
        ["command", *(command(cmds[n]) for n in ("calibration", "calibration_dense"))],
        ["cost J [N²·m²·s]", *(f"**{d['cost']:.2f}**" for d in cols)],
        [
            "max \\|u\\| (stance knee, stance hip, swing hip, swing knee) [N·m]",
            *(joints(x["max_abs_u"]) for x in m),
        ],
        [
            "max \\|dq\\|, friction, min F_z, max \\|tau_v\\|",
            *(
                f"{x['max_abs_dq']:.3f}, {x['max_friction']:.4f}, {x['min_fz']:.2f} N, "
                f"{x['max_abs_tau_v']:.3f}"
                for x in m
            ),
        ],
        ["exact swing-tibia clearance [m]", *(f"{x['min_clearance']:.4f}" for x in m)],
        ["starts (J, SLSQP iterations)", *(starts_cell(d) for d in cols)],
        ["iterations", *(iterations_cell(d) for d in cols)],
    ]
    head = ["", "limits at the 41 samples (`--dense-factor 1`)", "limits on the 10× grid (default)"]
    return md_table(head, rows)


def calibration_between_samples_table() -> str:
    """The 41-sample calibration optimum (tests/golden/calibration.json) evaluated on the 10x
    dense grid: where it leaves the limits between the samples."""
    import numpy as np

    import rabbit_pin as rp
    from rabbit_pin.formulations import formulation_for
    from rabbit_pin.problem import ClimbProblem
    from rabbit_pin.solution import metrics

    d = json.loads((GOLDEN / "calibration.json").read_text())
    problem = ClimbProblem.from_dict(d["problem"]).with_(dense_factor=10)
    robot = rp.load_rabbit()
    form = formulation_for(robot, problem)
    x = form.decision(np.asarray(d["coefficients"]["bernstein"], dtype=float))
    s = form.motion(x, form.dense_grid)
    m = metrics(robot, problem, s.t, s.q, s.dq, s.ddq)
    lim = problem.limits
    rows = [
        ["max friction \\|F_x\\|/F_z", f"≤ {lim.mu:g}", f"{m['max_friction']:.4f}"],
        ["max \\|tau_v\\| [N·m]", f"≤ {lim.tau_v:g}", f"{m['max_abs_tau_v']:.4f}"],
        [
            "swing-tibia clearance minus its ramped requirement [mm]",
            "≥ 0",
            f"{1e3 * m['min_clearance_slack']:.2f}",
        ],
        ["max violation (normalized)", "≤ 1e-06", f"{m['max_violation']:.2g}"],
    ]
    head = ["metric", "limit", f"the 41-sample optimum on the {len(s.t)}-sample grid"]
    return md_table(head, rows)


def tau_v_degree_table() -> str:
    """tau_v against the degree (docs/results/tau_v_degree.json)."""
    rows = []
    for out in results("tau_v_degree")["outputs"]:
        for r in out["lines"]:
            ok = "yes" if r["success"] else f"**no**: {r['message']}"
            rows.append(
                [
                    str(r["degree"]),
                    f"{r['eps']:g}",
                    ok,
                    f"{r['cost']:.1f}",
                    f"{r['max_abs_tau_v']:#.4g}",
                    f"{r['max_abs_u']:.1f}",
                    str(r["iterations"]),
                ]
            )
    head = [
        "degree",
        "EPS [N·m]",
        "success",
        "cost J",
        "max \\|tau_v\\| dense [N·m]",
        "max \\|u\\| [N·m]",
        "iterations",
    ]
    return md_table(head, rows) + caption(measured("tau_v_degree"))


# --- beyond-the-paper.md -----------------------------------------------------------------------


def formulations_table() -> str:
    """The three formulations side by side (tests/golden/{climb,periodic,exact}.json)."""
    cols = [golden(n) for n in ("climb", "periodic", "exact")]
    m = [d["metrics"] for d in cols]
    mu = [d["problem"]["limits"]["mu"] for d in cols]

    def impact(x, cone):
        f = x["impact_friction"]
        return f"{f:.3g}" + (f" (outside the {cone:g} cone)" if f > cone else "")

    rows = [
        ["cost J [N²·m²·s]", *(f"{d['cost']:.2f}" for d in cols)],
        [
            "max \\|u\\| (stance knee, stance hip, swing hip, swing knee) [N·m]",
            *(joints(x["max_abs_u"]) for x in m),
        ],
        ["max \\|dq\\| [rad/s]", *(f"{x['max_abs_dq']:.2f}" for x in m)],
        ["max required friction", *(f"{x['max_friction']:.3f}" for x in m)],
        ["min F_z [N]", *(f"{x['min_fz']:.1f}" for x in m)],
        ["max \\|tau_v\\| on the dense grid [N·m]", *(small(x["max_abs_tau_v"]) for x in m)],
        ["min clearance [m]", *(f"{x['min_clearance']:.4f}" for x in m)],
        [
            "periodicity \\|dq(0) − dq⁺\\| [rad/s]",
            *(small(x["periodicity_residual"], ".2f") for x in m),
        ],
        ["impact impulse \\|F_x\\|/F_z", *(impact(x, c) for x, c in zip(m, mu, strict=True))],
        ["lift-off speed of the old stance foot [m/s]", *(f"{x['liftoff_speed']:.3f}" for x in m)],
        ["iterations", *(iterations_cell(d) for d in cols)],
    ]
    head = [
        "metric",
        "paper formulation (Table 2, degree 4)",
        "periodic, polynomials in time (degree 6)",
        "periodic, exact zero dynamics (Bézier degree 6)",
    ]
    return md_table(head, rows)


def _push(gait: dict, engine: str, push: float) -> dict:
    return next(p for p in gait["pushes"] if p["engine"] == engine and p["push"] == push)


def _push_cell(p: dict, detail: bool = True) -> str:
    if not p["clean"]:
        return f"**{p['ending']}** at {p['end_time']:.3f} s"
    out = f"clean; {p['first_step']:.3f} s"
    return out + (f"; {p['max_friction']:.3f}, {p['min_fz']:.1f} N" if detail else "")


def _zero_dynamics_cell(z: dict) -> str:
    if z["min_fz"] < 0:
        return f"{z['min_fz']:.1f} N (lifts off)"
    return f"{z['min_fz']:.1f} N / {z['max_friction']:.3f}"


def _simulated(out: dict) -> str:
    """A recorded simulation as a push cell: its first step that is not clean, or clean."""
    bad = next((st for st in out["steps"] if not st["ok"]), None)
    return "clean" if bad is None else f"**{bad['ending']}** at {bad['end_time']:.3f} s"


def robust_gait_table() -> str:
    """The nominal exact gait against the push-margin gait (benchmarks/robust_gait.json) and
    the same posture without the margin (docs/results/no_margin.json)."""
    g = bench("robust_gait")
    nom, rob = g["nominal"], g["robust"]
    free = results("no_margin")["outputs"][0]["solution"]
    row_free = free["metrics"]
    rows = [
        ["cost J [N²·m²·s]", f"{nom['cost']:.2f}", f"**{rob['cost']:.2f}**", f"{free['cost']:.2f}"],
        [
            "max \\|u\\| (stance knee, stance hip, swing hip, swing knee) [N·m]",
            joints(nom["max_abs_u"]),
            joints(rob["max_abs_u"]),
            joints(row_free["max_abs_u"]),
        ],
        [
            "planned step: min F_z / max \\|F_x\\|/F_z",
            f"{nom['min_fz']:.1f} N / {nom['max_friction']:.3f}",
            f"{rob['min_fz']:.1f} N / {rob['max_friction']:.3f}",
            f"{row_free['min_fz']:.1f} N / {row_free['max_friction']:.3f}",
        ],
        *(
            [
                f"zero dynamics pushed by {k}: min F_z / max \\|F_x\\|/F_z",
                _zero_dynamics_cell(nom["pushed_zero_dynamics"][k]),
                _zero_dynamics_cell(rob["pushed_zero_dynamics"][k]),
                "",
            ]
            for k in ("+0.3", "-0.3")
        ),
        [
            "return map, max \\|eigenvalue\\| (rigid)",
            f"{nom['max_abs_eigenvalue']:.3f}",
            f"{rob['max_abs_eigenvalue']:.3f}",
            "",
        ],
        [
            "+0.3 push, rigid / MuJoCo",
            *(
                " / ".join(_push_cell(_push(x, e, 0.3), detail=False) for e in ("rigid", "mujoco"))
                for x in (nom, rob)
            ),
            " / ".join(_simulated(o) for o in results("no_margin")["outputs"][1:]),
        ],
    ]
    head = ["metric", "nominal exact gait", "robust gait", "same posture, no push margin"]
    return md_table(head, rows) + caption(measured("no_margin"))


def push_table() -> str:
    """The push tables of both gaits in both engines (benchmarks/robust_gait.json)."""
    g = bench("robust_gait")
    pushes = sorted({p["push"] for p in g["nominal"]["pushes"]})
    rows = []
    for push in pushes:
        edge = abs(push) == max(abs(p) for p in pushes)
        cells = [_push_cell(_push(g[gait], e, push), detail=edge or push > 0)
                 for gait in ("nominal", "robust") for e in ("rigid", "mujoco")]  # fmt: skip
        rows.append([f"{push:+.1f}" if push else "0", *cells])
    head = ["push on dq1 [rad/s]", "nominal, rigid", "nominal, MuJoCo", "robust, rigid",
            "robust, MuJoCo"]  # fmt: skip
    return md_table(head, rows)


def _limits_cell(p: dict) -> str:
    lim = p["limits"]
    knee = "the URDF's knee range" if lim.get("knee") is None else f"knees in {lim['knee']}"
    return (
        f"{lim['torque']:g} N·m, {lim['speed']:g} rad/s, {knee}, F_z ≥ {lim['normal_force']:g} N, "
        f"\\|tau_v\\| ≤ {lim['tau_v']:g} N·m, μ {lim['mu']:g}, {lim['clearance']:g} m clearance"
    )


def robots_table() -> str:
    """Bolt and the five-link walker (docs/results/robots.json)."""
    outs = [o for o in results("robots")["outputs"] if "solution" in o]
    sols = [o["solution"] for o in outs]
    m = [s["metrics"] for s in sols]
    rows = [
        ["command", *(f"`{o['command']}`" for o in outs)],
        ["limits", *(_limits_cell(s["problem"]) for s in sols)],
        ["success", *("yes" if s["success"] else f"**no**: {s['message']}" for s in sols)],
        ["cost J [N²·m²·s]", *(f"{s['cost']:#.4g}" for s in sols)],
        [
            "max \\|u\\| (stance knee, stance hip, swing hip, swing knee) [N·m]",
            *(joints(x["max_abs_u"], ".2f") for x in m),
        ],
        ["max \\|dq\\| [rad/s]", *(f"{x['max_abs_dq']:.2f}" for x in m)],
        ["max friction \\|F_x\\|/F_z", *(f"{x['max_friction']:.3f}" for x in m)],
        ["min F_z [N]", *(f"{x['min_fz']:.2f}" for x in m)],
        ["max \\|tau_v\\| [N·m]", *(f"{x['max_abs_tau_v']:.4f}" for x in m)],
        ["min swing-tibia clearance [m]", *(f"{x['min_clearance']:.4f}" for x in m)],
        ["iterations", *(str(s["iterations"]) for s in sols)],
    ]
    head = ["metric", *(o["label"] for o in outs)]
    return md_table(head, rows) + caption(measured("robots"))


# --- atlas.md ----------------------------------------------------------------------------------


def _atlas_rows() -> list[dict]:
    return next(o["rows"] for o in results("atlas")["outputs"] if "rows" in o)


def atlas_cost_table() -> str:
    """RABBIT's atlas: J over rise and duration, * where the refinement pass replaced the row
    (docs/results/atlas.json)."""
    rows = _atlas_rows()
    rises = sorted({r["rise"] for r in rows})
    durations = sorted({r["duration"] for r in rows})
    cell = {(r["rise"], r["duration"]): r for r in rows}
    out = []
    for rise in rises:
        cells = []
        for T in durations:
            r = cell.get((rise, T))
            if r is None or not r["success"]:
                cells.append("—" if r is None else "infeasible")
                continue
            star = "*" if str(r.get("start", "")).startswith("refined") else ""
            cells.append(f"{r['cost']:.0f}{star}")
        out.append([f"{100 * rise:g} cm", *cells])
    head = ["rise \\ T", *(f"{T:.1f} s" for T in durations)]
    feasible = sum(r["success"] for r in rows)
    refined = sum(str(r.get("start", "")).startswith("refined") for r in rows)
    note = (
        f"{feasible} of {len(rows)} points feasible; the refinement pass replaced {refined} rows "
        "(*). " + measured("atlas")
    )
    return md_table(head, out) + caption(note)


def atlas_smoothness_table() -> str:
    """The points more than 1.3x their cheaper duration neighbour, with the retimed
    neighbour's path (the smoothness script's output in docs/results/atlas.json)."""
    text = next(o["stdout"] for o in results("atlas")["outputs"] if "stdout" in o)
    rows = []
    for line in sorted(text.splitlines()[1:]):  # by rise, then duration
        w = line.split()
        if len(w) != 8 or re.search(r"[a-z]", line):  # the header and the count line
            continue
        rise, T, J, nT, nJ, ratio, rJ, rv = map(float, w)
        retimed = f"{rJ:.0f}" + ("" if rv <= 1e-6 else f" ({rv:.3g})")
        rows.append(
            [
                f"{100 * rise:g} cm, {T:.1f} s",
                f"{J:.0f}",
                f"{nT:.1f} s: {nJ:.0f}",
                f"{ratio:.2f}",
                retimed,
            ]  # fmt: skip
        )
    retimed = "that neighbour's path retimed to this T: J (its worst normalized violation)"
    head = ["point", "J", "cheaper neighbour: T, J", "ratio", retimed]
    return md_table(head, rows)


# --- benchmarks.md -----------------------------------------------------------------------------


def solves_table() -> str:
    """The whole solves of benchmarks/results.json: call and solve times (median, spread),
    iterations (chosen start + certificate), J."""
    r = bench("results")
    rows = []
    for s in r["solves"]:
        cert = s["certificate_iterations"]
        its = f"{s['iterations'] - cert} + {cert}" if cert else str(s["iterations"])
        if s["derivatives"] == "fd" and not s["success"]:
            its += " (limit)"
        J = f"{s['cost']:.2f}" if s["success"] or s["derivatives"] == "fd" else "(no optimum)"
        spread = f"({s['wall_min_s']:.2f}-{s['wall_max_s']:.2f})" if s["repeat"] > 1 else "(once)"
        rows.append(
            [
                s["case"],
                f"{s['wall_median_s']:.2f} s {spread}",
                f"{s['solve_median_s']:.2f} s",
                its,
                J,
            ]  # fmt: skip
        )
    a = r.get("atlas")
    if a:
        rows.append(
            [f"the {a['points']}-point atlas, {a['workers']} workers, in-process",
             f"{a['wall_s']:.1f} s", "", "", f"{a['feasible']} of {a['points']} feasible"]
        )  # fmt: skip
    m, v = r["machine"], r["versions"]
    note = (
        f"From `benchmarks/results.json` ({m['cpus']} cores, Python {m['python']}, numpy "
        f"{v['numpy']}, scipy {v['scipy']}, pin {v['pin']}; median of {r['solves'][0]['repeat']} "
        "repetitions, min-max spread)."
    )
    return md_table(["case", "call (spread)", "solve", "iterations", "J"], rows) + caption(note)


def _time(seconds: float) -> str:
    us = seconds * 1e6
    return f"{us / 1000:.2f} ms" if us >= 1000 else f"{us:.3g} µs"


#: The issue's per-sample targets for the contact inverse dynamics, x a bare pin.rnea.
ID_TARGET = {"": 5.0, " +derivatives": 15.0}


def dynamics_table() -> str:
    """Pinocchio's calls and the contact inverse dynamics over N samples, per call and per
    sample against pin.rnea (benchmarks/results.json)."""
    res = bench("results")["results"]
    rows = []
    for name, r in res.items():
        target = ""
        if name.startswith("inverse_dynamics"):
            goal = ID_TARGET[" +derivatives" if name.endswith("+derivatives") else ""]
            verdict = "met" if r["ratio_to_rnea"] <= goal else "**missed**"
            target = f"≤ {goal:g}: {verdict}"
        rows.append([f"`{name}`", _time(r["median_s"]), _time(r["per_sample_s"]),
                     f"{r['ratio_to_rnea']:.2f}", target])  # fmt: skip
    for name, r in bench("results")["reference"]["rows"].items():
        rows.append([name + " (the tests' oracle)", _time(r["median_s"]),
                     _time(r["per_sample_s"]), f"{r['ratio_to_rnea']:.1f}", ""])  # fmt: skip
    head = ["call", "median per call", "per sample", "× rnea (per sample)", "target"]
    return md_table(head, rows)


def evaluation_table() -> str:
    """One evaluation of the default climb's cost, rows and Jacobians (benchmarks/results.json)."""
    ev = bench("results")["evaluation"]
    rows = [[name, _time(r["median_s"])] for name, r in ev["rows"].items()]
    note = (
        f"{ev['samples']} samples, {ev['path_rows']} path rows with analytic Jacobian, "
        f"{ev['linear_rows']} linear rows."
    )
    return md_table(["evaluation", "median"], rows) + caption(note)


def single_sample_table() -> str:
    """The simulator's single-sample dynamics (benchmarks/single_sample.json)."""
    d = bench("single_sample")
    rows = []
    for name, r in d["rows"].items():
        target = "" if r["target"] is None else f"≤ {r['target']:g}: "
        if target:
            target += "met" if r["ratio_to_rnea"] <= r["target"] else "**missed**"
        spread = f"{_time(r['median_s'])} ({_time(r['min_s'])}–{_time(r['max_s'])})"
        rows.append([f"`{name}`", spread, f"{r['ratio_to_rnea']:.1f}", target])
    sims = ", ".join(f"{k} {v['wall_s']:.2f} s" for k, v in (d.get("simulation") or {}).items())
    note = f"`--simulate`: {sims}." if sims else ""
    head = ["call", "median (min–max)", "× rnea", "target"]
    return md_table(head, rows) + (caption(note) if note else "")


# --- periodic-tau-v.md -------------------------------------------------------------------------

#: The runs of benchmarks/periodic_tau_v.json in the first table, and in the re-check.
STUDY_RUNS = ("SLSQP", "SLSQP-factor-0.85", "SLSQP-16-20", "SLSQP-18-cold", "SLSQP-20-cold",
              "SLSQP-20-cold-factor-0.5")  # fmt: skip
RECHECK_RUNS = ("SLSQP-recheck", "SLSQP-recheck-10-16")
#: The independent IPOPT solve of the issue (not ours, not in a file): degree -> (limits at the
#: 41 samples, every limit on the dense grid) [N m], None where not given.
IPOPT = {8: (5.57, None), 12: (2.42, None), 16: (1.69, 2.90), 20: (0.63, 2.12)}


def _chains(labels) -> list[tuple[str, dict]]:
    runs = bench("periodic_tau_v")["runs"]
    return [(label, c) for label in labels for c in runs[label]["chains"]]


def _best(chain: dict) -> dict | None:
    ok = [s for s in chain["steps"] if s["success"]]
    return min(ok, key=lambda s: s["max_abs_tau_v"]) if ok else None


def _chain_start(chain: dict) -> str:
    """How the chain started: cold (the bounds its cold starts tried) or the lower degree's
    lowest-|tau_v| solution elevated."""
    if chain["start"] != "cold":
        return "lower degree elevated"
    tried = ", ".join(
        f"{s['bound']:g} {'ok' if s['success'] else 'failed'}"
        for s in chain["steps"]
        if s["kind"] == "start"
    )
    return f"cold ({tried})"


def _study_rows(labels, extra=None) -> list[list[str]]:
    rows = []
    for label, c in sorted(_chains(labels), key=lambda lc: (lc[1]["degree"], _key(lc[1]))):
        b = _best(c)
        n, bad = len(c["steps"]), sum(not s["success"] for s in c["steps"])
        if b is None:
            cells = ["none", "—", "—"]
        else:
            cells = [f"{b['max_abs_tau_v']:.2f} ({b['bound']:.2f})", f"{b['cost']:.1f}",
                     joints(b["max_abs_u_joints"])]  # fmt: skip
        row = [str(c["degree"]), cells[0], _chain_start(c), *cells[1:], f"{n} / {bad}", label]
        rows.append(row + ([extra(c)] if extra else []))
    return rows


def _key(chain: dict) -> float:
    b = _best(chain)
    return math.inf if b is None else b["max_abs_tau_v"]


STUDY_HEAD = ["degree", "dense max \\|tau_v\\| [N·m] (bound)", "start of the chain (bounds tried)",
              "cost J [N²·m²·s]", "max \\|u\\| [N·m]", "solves / failures", "run"]  # fmt: skip


def periodic_study_table() -> str:
    """Every chain of the study's runs (benchmarks/periodic_tau_v.json): its lowest
    successful dense-grid max |tau_v|."""
    return md_table(STUDY_HEAD, _study_rows(STUDY_RUNS))


def periodic_trust_constr_table() -> str:
    """The trust-constr chains of the study (runs trust-constr, trust-constr-cold)."""
    return md_table(STUDY_HEAD, _study_rows(("trust-constr", "trust-constr-cold")))


def _lowest(labels, degree: int) -> float | None:
    vals = [_key(c) for _, c in _chains(labels) if c["degree"] == degree]
    vals = [v for v in vals if math.isfinite(v)]
    return min(vals) if vals else None


def periodic_recheck_table() -> str:
    """The re-check on later code (runs SLSQP-recheck*), beside the study's factor-0.7 run."""

    def before(c):
        v = _lowest(("SLSQP", "SLSQP-16-20"), c["degree"])
        return "—" if v is None else f"{v:.2f}"

    return md_table([*STUDY_HEAD, "before (factor 0.7)"], _study_rows(RECHECK_RUNS, before))


def periodic_ipopt_table() -> str:
    """Our lowest per degree (every SLSQP run) against the independent IPOPT figures."""
    labels = STUDY_RUNS + RECHECK_RUNS
    degrees = sorted({c["degree"] for _, c in _chains(labels)} | set(IPOPT))
    rows = []
    for d in degrees:
        ours = _lowest(labels, d)
        ip = IPOPT.get(d, (None, None))
        rows.append([str(d), "none" if ours is None else f"{ours:.2f}",
                     *("—" if v is None else f"{v:.2f}" for v in ip)])  # fmt: skip
    head = ["degree", "this solver, dense grid [N·m]", "IPOPT, limits at the 41 samples [N·m]",
            "IPOPT, dense grid [N·m]"]  # fmt: skip
    return md_table(head, rows)


def continuation_table() -> str:
    """What the page's continuation example prints (docs/results/continuation.json)."""
    out = results("continuation")["outputs"][0]["stdout"].split()
    tau_v, cost = float(out[0]), float(out[1])
    u = [float(x.strip("[],")) for x in out[2:] if x.strip("[],")]
    row = ["8", f"{tau_v:.2f}", f"{cost:.1f}", joints(u)]
    head = ["degree", "dense max \\|tau_v\\| [N·m]", "cost J [N²·m²·s]", "max \\|u\\| [N·m]"]
    return md_table(head, [row]) + caption(measured("continuation"))


# --- coordinates.md ----------------------------------------------------------------------------


def model_table() -> str:
    """The paper's Table 1 as models/rabbit.urdf gives it (masses, I_yy, lengths, COMs)."""
    import xml.etree.ElementTree as ET

    root = ET.parse(ROOT / "models" / "rabbit.urdf").getroot()
    links = {ln.get("name"): ln for ln in root.iter("link")}
    joints_ = {j.find("child").get("link"): j for j in root.iter("joint")}

    def inertial(name):
        i = links[name].find("inertial")
        z = float(i.find("origin").get("xyz").split()[2])
        return float(i.find("mass").get("value")), float(i.find("inertia").get("iyy")), z

    def length(child):
        return abs(float(joints_[child].find("origin").get("xyz").split()[2]))

    torso, femur, tibia = (inertial(n) for n in ("torso", "left_femur", "left_tibia"))
    rows = [
        ["torso", f"{torso[0]:g}", f"{torso[1]:g}", f"{length('head'):g}",
         f"{torso[2]:g} m above the hip, along the torso"],
        ["femur (×2)", f"{femur[0]:g}", f"{femur[1]:g}", f"{length('left_tibia'):g}",
         f"{-femur[2]:g} m below the hip, along the femur"],
        ["tibia (×2)", f"{tibia[0]:g}", f"{tibia[1]:g}", f"{length('left_foot'):g}",
         f"{-tibia[2]:g} m below the knee, along the tibia"],
    ]  # fmt: skip
    head = ["segment", "mass [kg]", "inertia about its COM, y axis [kg·m²]", "length [m]", "COM"]
    total = torso[0] + 2 * femur[0] + 2 * tibia[0]
    return md_table(head, rows) + caption(f"From `models/rabbit.urdf`: total mass {total:g} kg.")


#: name -> (the table's generator, its sources as the marker line names them)


def _bench_caption(name: str) -> str:
    """The date and Python a benchmark JSON records, for a table's caption."""
    data = bench(name)
    return caption(f"{name}.json: written {data.get('date', '?')} by `python benchmarks/{name}.py`")


def free_postures_table() -> str:
    """Every gait of benchmarks/free_posture.py: the rule postures against the free ones."""
    rows = []
    for name, g in bench("free_posture")["gaits"].items():
        if "cost" not in g:
            rows.append([name, f"`{g['command']}`", f"exit {g['exit']}", *[""] * 7])
            continue
        bound = f" ({g['duration_on_bound']} bound)" if g.get("duration_on_bound") else ""
        lean = g["torso_lean_range"]
        rows.append(
            [
                name,
                f"`{g['command']}`",
                f"{g['cost']:.2f}",
                f"{g['duration']:.3f}{bound}",
                ", ".join(f"{v:.3f}" for v in g["q_start"]),
                f"{g['foot_offset']:+.3f}",
                f"{lean[0]:.3f} .. {lean[1]:.3f}",
                f"{g['max_abs_u_all']:.1f}",
                f"{g['impact_friction']:.3f}",
                f"{g['wall_time']:.1f}",
            ]
        )
    head = ["gait", "command", "J [N²·m²·s]", "T [s]", "q(0) [rad]", "foot offset [m]",
            "torso lean [rad]", "max \\|u\\| [N·m]", "impact \\|F_x\\|/F_z",
            "wall time [s], 2 cores"]  # fmt: skip
    return md_table(head, rows) + _bench_caption("free_posture")


def free_simulation_table() -> str:
    """The closed loop of the free exact gaits (benchmarks/free_posture.json): clean steps of 10
    per engine and push."""
    rows = []
    for name, g in bench("free_posture")["gaits"].items():
        for run, out in g.get("simulation", {}).items():
            engine, push = run.split()
            rows.append([name, engine, push, f"{out['clean_steps']} of {out['of']}"])
    head = ["gait", "engine", "push on dq1 [rad/s]", "clean stairs (ground friction 0.69)"]
    return md_table(head, rows) + _bench_caption("free_posture")


def readme_free_table() -> str:
    """The README's free-posture rows (benchmarks/free_posture.json)."""
    rows = []
    for name, g in bench("free_posture")["gaits"].items():
        if "cost" not in g:
            continue
        bound = " (bound)" if g.get("duration_on_bound") else ""
        lean = g["torso_lean_range"]
        rows.append([name, f"{g['cost']:.2f}", f"{g['duration']:.2f}{bound}",
                     f"{lean[0]:.2f} .. {lean[1]:.2f}", f"{g['max_abs_u_all']:.1f}"])  # fmt: skip
    head = ["gait (20 × 40 cm)", "J [N²·m²·s]", "T [s]", "torso lean [rad]", "max \\|u\\| [N·m]"]
    return md_table(head, rows)


def replanning_table() -> str:
    """Section 8 of benchmarks/run.py (benchmarks/results.json's "replanning")."""
    r = bench("results")["replanning"]
    rows = []
    for pair in r["pairs"]:
        change = ", ".join(f"{k} {v:g}" for k, v in pair["change"].items())
        c, w = pair["cold"], pair["warm"]
        rows.append(
            [
                f"{change} (from {pair['from']['rise']:g} m)",
                f"{c['F']:.0f} F ({c['s']:.3f} s)",
                f"{w['F']:.0f} F ({w['s']:.3f} s)",
                str(w["iterations"]),
                f"{c['cost']:.4f}",
                f"{w['cost']:.4f}",
                "yes" if pair["same_optimum"] else "**no**",
            ]
        )
    head = ["pair", "cold", "warm", "warm iterations", "J cold", "J warm",
            "the warm re-solve reached it (no cold fallback)"]  # fmt: skip
    tail = caption(
        f"F = {r['F_s'] * 1e3:.3f} ms. Warm: median {r['warm_median_F']:.0f} F, worst "
        f"{r['warm_worst_F']:.0f} F; cold median {r['cold_median_F']:.0f} F; the cold optimum "
        f"reached warm in {r['same_optimum']} of {len(r['pairs'])} pairs."
    )
    return md_table(head, rows) + tail


TABLES: dict[str, tuple[Callable[[], str], str]] = {
    "results": (results_table, "tests/golden/{climb,descend,walk}.json"),
    "calibration": (calibration_table, "tests/golden/calibration{,_dense}.json"),
    "calibration-between-samples": (
        calibration_between_samples_table,
        "tests/golden/calibration.json, its coefficients on the 10x grid",
    ),
    "tau-v-degree": (tau_v_degree_table, "docs/results/tau_v_degree.json"),
    "formulations": (formulations_table, "tests/golden/{climb,periodic,exact}.json"),
    "robust-gait": (robust_gait_table, "benchmarks/robust_gait.json, docs/results/no_margin.json"),
    "pushes": (push_table, "benchmarks/robust_gait.json"),
    "robots": (robots_table, "docs/results/robots.json"),
    "atlas-costs": (atlas_cost_table, "docs/results/atlas.json"),
    "atlas-smoothness": (atlas_smoothness_table, "docs/results/atlas.json"),
    "solves": (solves_table, "benchmarks/results.json"),
    "dynamics": (dynamics_table, "benchmarks/results.json"),
    "evaluation": (evaluation_table, "benchmarks/results.json"),
    "single-sample": (single_sample_table, "benchmarks/single_sample.json"),
    "periodic-study": (periodic_study_table, "benchmarks/periodic_tau_v.json"),
    "periodic-recheck": (periodic_recheck_table, "benchmarks/periodic_tau_v.json"),
    "periodic-trust-constr": (periodic_trust_constr_table, "benchmarks/periodic_tau_v.json"),
    "periodic-ipopt": (periodic_ipopt_table, "benchmarks/periodic_tau_v.json and the issue"),
    "continuation": (continuation_table, "docs/results/continuation.json"),
    "model": (model_table, "models/rabbit.urdf"),
    "free-postures": (free_postures_table, "benchmarks/free_posture.json"),
    "free-simulation": (free_simulation_table, "benchmarks/free_posture.json"),
    "readme-free-postures": (readme_free_table, "benchmarks/free_posture.json"),
    "replanning": (replanning_table, "benchmarks/results.json"),
}


def marker(name: str) -> str:
    return f"<!-- table: {name} (generated from {TABLES[name][1]} by {REFRESH}) -->"


def blocks(text: str) -> list[re.Match]:
    return list(BLOCK.finditer(text))


def block_name(m: re.Match) -> str:
    return "results" if m.group("legacy") else m.group("name")


def render(text: str) -> str:
    """``text`` with every generated table (and its marker line) made afresh."""

    def fresh(m: re.Match) -> str:
        name = block_name(m)
        opening = m.group("open") if m.group("legacy") else marker(name)
        closing = "<!-- /results-table -->" if m.group("legacy") else "<!-- /table -->"
        return f"{opening}\n\n{TABLES[name][0]()}\n\n{closing}"

    return BLOCK.sub(fresh, text)


# --- recording the docs' own commands ----------------------------------------------------------

#: name -> (label, command) of each command whose output docs/results/NAME.json keeps, run in
#: one scratch folder in turn. A command ending in "--output DIR" is kept as its solution's
#: summary (a sweep: its rows); a benchmark printing JSON lines as those lines; any other as
#: its stdout. "python DOC.md" runs the page's first Python block.
RECORDS: dict[str, list[tuple[str, str]]] = {
    "tau_v_degree": [
        ("4", "python benchmarks/tau_v_degree.py 4 1 0.1 0.01"),
        ("6", "python benchmarks/tau_v_degree.py 6 1 0.01 0.001"),
        ("8", "python benchmarks/tau_v_degree.py 8 1 0.01 0.001"),
    ],
    "robots": [
        (
            "Bolt, 5 × 10 cm stairs",
            "rabbit-pin climb --robot bolt --rise 0.05 --tread 0.10 --output bolt",
        ),
        (
            "Bolt, `--knee-bend 0.1`",
            "rabbit-pin climb --robot bolt --rise 0.05 --tread 0.10 --knee-bend 0.1 "
            "--output bolt_knee",
        ),
        ("", "python tests/five_link_urdf.py walker.urdf"),
        (
            "five-link walker, 10 × 40 cm stairs",
            "rabbit-pin climb --robot walker.urdf --rise 0.1 --tread 0.4 --knee-bend 0.1 "
            "--output walker",
        ),
        (
            "five-link walker, 15 × 40 cm stairs",
            "rabbit-pin climb --robot walker.urdf --rise 0.15 --tread 0.4 --knee-bend 0.1 "
            "--output walker15",
        ),
    ],  # fmt: skip
    "atlas": [
        (
            "sweep",
            "rabbit-pin sweep --rise 0:0.25:11 --duration 0.4:0.8:5 --workers 2 "
            "--timeout 120 --output atlas",
        ),
        ("smoothness", "python benchmarks/atlas_smoothness.py atlas"),
    ],  # fmt: skip
    "continuation": [("example", "python docs/periodic-tau-v.md")],
    "no_margin": [
        (
            "same posture, no push margin",
            "rabbit-pin climb --exact --hip-back 0.4 --torso-lean 0.10 --degree 8 --duration 0.55 "
            "--mu 0.55 --normal-force 30 --solver SLSQP --output no_margin",
        ),
        (
            "+0.3 push, rigid",
            "rabbit-pin simulate no_margin --stairs 10 --perturb 0.3 --mu 0.69 "
            "--output no_margin_rigid",
        ),
        (
            "+0.3 push, MuJoCo",
            "rabbit-pin simulate no_margin --stairs 10 --perturb 0.3 --mu 0.69 --engine mujoco "
            "--output no_margin_mujoco",
        ),
    ],
}
#: Keys of solution.json a results file keeps (not the trajectories).
KEPT = ("robot", "success", "status", "message", "iterations", "cost", "metrics", "problem")
#: Keys of a simulated step a results file keeps.
STEP_KEYS = ("ending", "end_time", "ok", "touchdown", "max_friction", "min_fz")
#: Keys of a sweep row a results file keeps.
ROW_KEYS = ("rise", "tread", "duration", "mu", "success", "status", "message", "cost",
            "iterations", "start")  # fmt: skip


def _argv(cmd: str) -> list[str]:
    words = shlex.split(cmd)
    if words[0] == "python":
        words[0] = sys.executable
        if words[1].endswith(".md"):
            page = (ROOT / words[1]).read_text()
            code = re.findall(r"^```python\n(.*?)^```", page, re.M | re.S)[0]
            return [sys.executable, "-c", code]
        words[1] = str(ROOT / words[1])
    elif words[0] == "rabbit-pin":
        quiet = ["--quiet", "--no-figures"] if words[1] in ("climb", "descend", "walk") else []
        quiet = quiet or (["--quiet"] if words[1] in ("sweep", "simulate") else [])
        words = [sys.executable, "-m", "rabbit_pin.cli", *words[1:], *quiet]
    return words


def _collect(cmd: str, stdout: str, where: Path) -> dict:
    words = shlex.split(cmd)
    if words[:2] == ["rabbit-pin", "simulate"]:
        out = where / (words[words.index("--output") + 1] if "--output" in words else words[2])
        data = json.loads((out / "simulation.json").read_text())
        return {"steps": [{k: v for k, v in st.items() if k in STEP_KEYS} for st in data["steps"]]}
    if "--output" in words:
        out = where / words[words.index("--output") + 1]
        if words[1] == "sweep":
            from rabbit_pin.sweep import sweep_rows

            rows = sweep_rows(out).values()
            return {"rows": [{k: r.get(k) for k in ROW_KEYS} for r in rows]}
        data = json.loads((out / "solution.json").read_text())
        return {"solution": {k: data[k] for k in KEPT}}
    lines = [ln for ln in stdout.splitlines() if ln.strip()]
    if lines and all(ln.startswith("{") for ln in lines):
        return {"lines": [json.loads(ln) for ln in lines]}
    return {"stdout": stdout}


def record(name: str, where: Path, run: bool = True, commit: str | None = None) -> Path:
    """Run (or, with ``run=False``, only collect) RECORDS[name] in ``where`` and write
    docs/results/NAME.json. Each command's stdout is ``where/NAME.<i>.out``."""
    import numpy
    import pinocchio
    import scipy

    where.mkdir(parents=True, exist_ok=True)
    outputs = []
    for i, (label, cmd) in enumerate(RECORDS[name]):  # each collected before the next runs
        log = where / f"{name}.{i}.out"
        if run:
            env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout's rabbit_pin
            proc = subprocess.run(_argv(cmd), cwd=where, capture_output=True, text=True, env=env)
            log.write_text(proc.stdout)
            print(f"{name}: exit {proc.returncode}: {cmd}", flush=True)
        if label:
            outputs.append(
                {"label": label, "command": cmd, **_collect(cmd, log.read_text(), where)}
            )
    sha = commit or subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                   capture_output=True, text=True).stdout.strip()  # fmt: skip
    machine = {
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "pinocchio": pinocchio.__version__,
    }
    try:
        import mujoco

        machine["mujoco"] = mujoco.__version__
    except ImportError:  # the extra is optional
        pass
    data = {
        "measured_on": datetime.date.today().isoformat(),
        "commit": sha,
        "machine": machine,
        "outputs": outputs,
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    return path


def scratch() -> Path:
    import tempfile

    return Path(tempfile.mkdtemp(prefix="rabbit_pin_docs_"))


def remove(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)
