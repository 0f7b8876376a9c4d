"""Free postures and durations (issue #25): every target command, solved by the CLI, beside the
gaits whose posture a rule picked; what the optimizer changed in the posture; the closed loop.

    PYTHONPATH=. python benchmarks/free_posture.py [--out DIR] [--json PATH] [--figure PNG]
                                                   [--only NAME ...] [--no-simulate]

For each command of :data:`GAITS`: exit code, J, T (and whether it ended on a bound), q(0),
the foot offset, the torso lean range on the dense grid, max |u|, the impact's friction, the
wall time of the solve; for the gaits marked ``simulate``, 10 stairs in the rigid model and in
MuJoCo (``--perturb`` pushes for the push-margin gait, ground friction 0.69). Writes the
figures to ``--json`` (default ``benchmarks/free_posture.json``), which docs/free-postures.md's
tables are generated from, and the stick diagrams of the rule and free postures to
``--figure`` (default ``docs/free-posture.png``). Several minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import time
from pathlib import Path

import numpy as np

import rabbit_pin as rp
from rabbit_pin.cli import main as cli

ROOT = Path(__file__).resolve().parent.parent
#: name -> (climb arguments, simulate: pushes to try in both engines, or None)
GAITS = {
    "rule periodic": (["--periodic", "--hip-back", "0.4", "--degree", "6"], None),
    "rule exact": (["--exact", "--hip-back", "0.4", "--degree", "6"], None),
    "free periodic 6": (["--periodic", "--free-posture", "--degree", "6"], None),
    "free periodic 8": (["--periodic", "--free-posture", "--degree", "8"], None),
    "free periodic, T free": (
        ["--periodic", "--free-posture", "--free-duration", "0.35:0.8", "--degree", "6"],
        None,
    ),
    "free periodic, torso 0.35": (
        ["--periodic", "--free-posture", "--torso-range", "-0.35:0.35", "--degree", "6"],
        None,
    ),
    "free periodic, torso 0.35, T free": (
        ["--periodic", "--free-posture", "--torso-range", "-0.35:0.35"]
        + ["--free-duration", "0.35:0.8", "--degree", "6"],
        None,
    ),
    "free exact": (["--exact", "--free-posture", "--degree", "6"], [0.0]),
    "free exact, push margin": (
        ["--exact", "--free-posture", "--push-margin", "0.3", "--degree", "8"]
        + ["--mu", "0.55", "--normal-force", "30"],
        [0.0, 0.3, -0.3],
    ),
}
#: The ground's friction and the stairs of the closed-loop runs.
MU, STAIRS = 0.69, 10


def quiet(argv: list[str]) -> int:
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        return cli(argv)


def solve(name: str, args: list[str], out: Path) -> dict:
    folder = out / name.replace(" ", "_").replace(",", "").replace(".", "")
    t0 = time.perf_counter()
    code = quiet(["climb", *args, "--no-figures", "--quiet", "--output", str(folder)])
    wall = time.perf_counter() - t0
    row = {"command": "rabbit-pin climb " + " ".join(args), "exit": code, "wall_time": wall}
    if code not in (0, 2):
        return row
    sol = rp.Solution.load(folder)
    m, p = sol.metrics, sol.problem
    free = sol.solver.get("free", {})
    row.update(
        folder=str(folder),
        success=sol.success,
        cost=sol.cost,
        duration=p.duration,
        duration_on_bound=free.get("duration_on_bound"),
        q_start=list(p.q_start),
        foot_offset=p.stairs.foot_offset,
        torso_lean_range=m["torso_lean_range"],
        max_abs_u=m["max_abs_u"],
        max_abs_u_all=m["max_abs_u_all"],
        impact_friction=m["impact_friction"],
        max_friction=m["max_friction"],
        max_abs_tau_v=m["max_abs_tau_v"],
        max_violation=m["max_violation"],
    )
    return row


def simulate(folder: str, pushes: list[float]) -> dict:
    out = {}
    for engine in ("rigid", "mujoco"):
        for push in pushes:
            sim = Path(folder) / f"sim_{engine}_{push:+g}"
            args = ["simulate", folder, "--stairs", str(STAIRS), "--mu", str(MU), "--quiet"]
            args += ["--engine", engine, "--perturb", str(push), "--no-poincare", "-o", str(sim)]
            code = quiet(args)
            steps = json.loads((sim / "simulation.json").read_text())["steps"]
            clean = sum(bool(s["ok"]) for s in steps)
            out[f"{engine} {push:+g}"] = {"exit": code, "clean_steps": clean, "of": STAIRS}
    return out


def figure(rows: dict, path: Path) -> None:
    """Stick diagrams of a rule posture and the free one (lift-off, mid-step, touch-down)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    robot = rp.load_rabbit()
    pairs = [("rule periodic", "posture by rule (hip-back 0.4)"),
             ("free periodic 6", "free posture"),
             ("free periodic, torso 0.35", "free posture, |torso| <= 0.35 rad")]  # fmt: skip
    fig, axes = plt.subplots(1, len(pairs), figsize=(4.2 * len(pairs), 4.4), sharey=True)
    for ax, (name, title) in zip(axes, pairs, strict=True):
        row = rows.get(name, {})
        if "folder" not in row:
            ax.set_title(f"{title}: not solved")
            continue
        sol = rp.Solution.load(row["folder"])
        st = sol.problem.stairs
        prof = st.profile(0.2, -1, 1)
        ax.fill_between(prof[:, 0], prof[:, 1], prof[:, 1].min() - 0.2, color="0.85")
        ax.plot(prof[:, 0], prof[:, 1], "k", lw=1)
        pts = robot.points(sol.q, sol.problem.stance)
        for i, color in zip(np.linspace(0, len(sol.t) - 1, 3).astype(int),
                            ("tab:blue", "tab:gray", "tab:red"), strict=True):  # fmt: skip
            for chain in (("stance_foot", "stance_knee", "hip", "head"),
                          ("hip", "swing_knee", "swing_foot")):  # fmt: skip
                ax.plot(*np.array([pts[n][i] for n in chain]).T, "-", color=color, lw=1.6)
        ax.plot(*pts["swing_foot"].T, ":", color="tab:orange", lw=1)
        lean = row["torso_lean_range"]
        ax.set_title(f"{title}\nJ = {row['cost']:.0f}, torso {lean[0]:.2f}..{lean[1]:.2f} rad",
                     fontsize=9)  # fmt: skip
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
    axes[0].set_ylabel("z [m]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("free_posture_runs"))
    ap.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "free_posture.json")
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "free-posture.png")
    ap.add_argument("--only", nargs="*", default=None, help=f"of {list(GAITS)}")
    ap.add_argument("--no-simulate", action="store_true")
    args = ap.parse_args(argv)
    rows = {}
    for name, (cmd, pushes) in GAITS.items():
        if args.only and name not in args.only:
            continue
        row = solve(name, cmd, args.out)
        if pushes and row.get("success") and not args.no_simulate:
            row["simulation"] = simulate(row["folder"], pushes)
        rows[name] = row
        lean = row.get("torso_lean_range", [np.nan, np.nan])
        print(
            f"{name:36s} exit {row['exit']}  J {row.get('cost', np.nan):9.2f}  "
            f"T {row.get('duration', np.nan):.3f} {row.get('duration_on_bound') or ''}  "
            f"lean {lean[0]:.3f}..{lean[1]:.3f}  max|u| {row.get('max_abs_u_all', np.nan):6.1f}  "
            f"imp mu {row.get('impact_friction', np.nan):.3f}  {row['wall_time']:.1f} s",
            flush=True,
        )
        for k, v in row.get("simulation", {}).items():
            print(f"    {k:14s} {v['clean_steps']}/{v['of']} clean (exit {v['exit']})")
    meta = {"python": sys.version.split()[0], "date": time.strftime("%Y-%m-%d"), "gaits": rows}
    args.json.write_text(json.dumps(meta, indent=1) + "\n")
    print(f"wrote {args.json}")
    if not args.only:
        figure(rows, args.figure)
        print(f"wrote {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
