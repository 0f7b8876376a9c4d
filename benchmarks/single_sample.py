"""Single-sample pinned dynamics (rabbit_pin.model.pinned) against a bare pin.rnea and batches.

    PYTHONPATH=. python benchmarks/single_sample.py [--quick] [--json PATH] [--simulate]

Times, at one state of RABBIT (left stance), a bare ``pin.rnea`` on the robot's own model and
the simulator's single-sample calls (``PinnedStance``: contact inverse dynamics, the terms M, H,
G, g0, the accelerations and the forward dynamics with the ground force), plus the batch path of
``rabbit_pin.model.dynamics`` called with one sample; each figure is the median of ``repeat``
runs of ``number`` calls, with the min-max spread, and its ratio to the rnea timed in the same
run. The issue's targets: contact inverse dynamics and forward dynamics <= 10 x rnea.
``--simulate`` also times 10 stairs of the exact periodic gait in the rigid simulator and in
MuJoCo (it solves the gait first, about 3 s). Writes ``benchmarks/single_sample.json``;
``benchmarks/run.py`` prints and stores the same rows (its section 2b).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import timeit
from pathlib import Path

import numpy as np
import pinocchio as pin

import rabbit_pin as rp
from rabbit_pin.model.dynamics import mass_matrix
from rabbit_pin.model.pinned import PinnedStance

#: name -> the issue's target ratio to rnea (None: no target)
TARGETS = {
    "PinnedStance.inverse (tau, grf)": 10.0,
    "PinnedStance.forward (ddq, grf)": 10.0,
}


def measure(fn, repeat: int, number: int) -> dict:
    times = np.array(timeit.repeat(fn, repeat=repeat, number=number)) / number
    return {
        "median_s": float(np.median(times)),
        "min_s": float(times.min()),
        "max_s": float(times.max()),
        "repeat": repeat,
        "number": number,
    }


def single_sample_rows(robot, repeat: int = 7, scale: float = 1.0) -> dict:
    """The rows (``measure`` dicts plus ``ratio_to_rnea`` and ``target``), rnea first."""
    p = PinnedStance(robot, "left")
    q, dq, ddq, u = np.full(5, 0.1), np.full(5, 0.5), np.full(5, 0.3), np.ones(4)
    x, v = robot.configuration(q), robot.velocity(q, dq)
    a = np.zeros(robot.model.nv)
    model, data = robot.model, robot.model.createData()
    n = max(10, int(20000 * scale))
    m = max(10, int(1000 * scale))
    calls = {
        "pin.rnea": (lambda: pin.rnea(model, data, x, v, a), n),
        "PinnedStance.inverse (tau, grf)": (lambda: p.inverse(q, dq, ddq), n),
        "PinnedStance.terms (M, H, G, g0)": (lambda: p.terms(q, dq), n),
        "PinnedStance.accelerations (ddq)": (lambda: p.accelerations(q, dq, u), n),
        "PinnedStance.forward (ddq, grf)": (lambda: p.forward(q, dq, u), n),
        "robot.inverse_dynamics, one sample": (
            lambda: robot.inverse_dynamics(q, dq, ddq, "left"),
            m,
        ),
        "robot.forward_dynamics, one sample": (
            lambda: robot.forward_dynamics(q, dq, u, "left"),
            m,
        ),
        "mass_matrix + inverse_dynamics(q, dq, 0)": (
            lambda: (
                mass_matrix(robot, q[None], "left"),
                robot.inverse_dynamics(q, dq, np.zeros(5), "left"),
            ),
            m,
        ),
    }
    rows = {name: measure(f, repeat, k) for name, (f, k) in calls.items()}
    base = rows["pin.rnea"]["median_s"]
    for name, r in rows.items():
        r["ratio_to_rnea"] = r["median_s"] / base
        r["target"] = TARGETS.get(name)
    return rows


def simulation_rows(robot) -> dict:
    """Wall time of 10 stairs of the exact periodic gait in each engine (no return map)."""
    import contextlib
    import io
    import tempfile

    from rabbit_pin.cli import main as cli

    with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):
        args = ["climb", "--exact", "--hip-back", "0.4", "--degree", "6", "--solver", "SLSQP"]
        if cli([*args, "--no-figures", "--quiet", "--output", tmp]) != 0:
            raise RuntimeError("the exact periodic gait did not solve")
        sol = rp.Solution.load(tmp)
    out = {}
    start = time.perf_counter()
    reports, _, _ = rp.Simulator(robot, sol).run(stairs=10)
    out["rigid, 10 stairs"] = {"wall_s": time.perf_counter() - start, "steps": len(reports)}
    try:
        from rabbit_pin.mujoco import simulate_mujoco

        steps = simulate_mujoco(robot, sol, stairs=1)[0]  # compiles MuJoCo's model once
    except rp.RabbitPinError:  # the mujoco extra is not installed (require_mujoco)
        return out
    start = time.perf_counter()
    steps = simulate_mujoco(robot, sol, stairs=10)[0]
    out["mujoco, 10 stairs"] = {"wall_s": time.perf_counter() - start, "steps": len(steps)}
    return out


def print_rows(rows: dict) -> None:
    print(f"{'call':<42} {'median':>9} {'min-max':>17} {'x rnea':>7} {'target':>8}")
    for name, r in rows.items():
        t = r["target"]
        verdict = (
            "" if t is None else (f"<= {t:g}: " + ("met" if r["ratio_to_rnea"] <= t else "MISSED"))
        )
        spread = f"{1e6 * r['min_s']:.2f}-{1e6 * r['max_s']:.2f}"
        print(
            f"{name:<42} {1e6 * r['median_s']:7.2f}us {spread:>15}us {r['ratio_to_rnea']:7.1f} "
            f"{verdict}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer calls (a few seconds)")
    ap.add_argument("--json", default="benchmarks/single_sample.json", help="where to write JSON")
    ap.add_argument("--simulate", action="store_true", help="also time 10 stairs per engine")
    args = ap.parse_args(argv)
    robot = rp.load_rabbit()
    repeat, scale = (3, 0.1) if args.quick else (7, 1.0)
    rows = single_sample_rows(robot, repeat, scale)
    print_rows(rows)
    sims = simulation_rows(robot) if args.simulate else None
    for name, r in (sims or {}).items():
        print(f"{name:<42} {r['wall_s']:7.2f} s ({r['steps']} steps)")
    out = {
        "machine": {"platform": platform.platform(), "python": sys.version.split()[0]},
        "versions": {"numpy": np.__version__, "pin": pin.__version__},
        "quick": args.quick,
        "rows": rows,
        "simulation": sims,
    }
    Path(args.json).write_text(json.dumps(out, indent=1))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
