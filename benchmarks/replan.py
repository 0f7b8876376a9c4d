"""Re-planning (issue #26): cold solves against warm re-solves from a neighbour's Solution, in
F (41 calls of Pinocchio's computeRNEADerivatives on the robot's own model, measured in the same
run) and in seconds.

    PYTHONPATH=. python benchmarks/replan.py [--repeat N] [--json PATH]

The twelve pairs: from the 20 cm / 40 cm / 0.5 s optimum to rise 0.19, 0.21, 0.25, tread 0.38,
0.42, duration 0.49, 0.51, 0.6; and from the 10 cm optimum to 0.09, 0.11, 0.15 and level
ground. For each: the cold default solve (multi-start, certificate) and the warm re-solve
(``rp.solve(problem, robot, initial=neighbour)``), their times (median of ``--repeat``),
iterations, evaluations, costs, and whether the warm one reached the cold optimum (cost within
1e-6 relative, the same verdict) -- a different optimum is a failure, reported as such.
Writes the table to ``--json`` (default: the "replanning" entry of benchmarks/results.json).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import rabbit_pin as rp

ROOT = Path(__file__).resolve().parent.parent
BASE = {"rise": 0.2, "tread": 0.4, "duration": 0.5}
LOW = {"rise": 0.1, "tread": 0.4, "duration": 0.5}
PAIRS = [
    (BASE, {"rise": 0.19}),
    (BASE, {"rise": 0.21}),
    (BASE, {"rise": 0.25}),
    (BASE, {"tread": 0.38}),
    (BASE, {"tread": 0.42}),
    (BASE, {"duration": 0.49}),
    (BASE, {"duration": 0.51}),
    (BASE, {"duration": 0.6}),
    (LOW, {"rise": 0.09}),
    (LOW, {"rise": 0.11}),
    (LOW, {"rise": 0.15}),
    (LOW, {"rise": 0.0}),
]
#: The warm optimum is the cold one when their costs agree to this (relative).
SAME_OPTIMUM = 1e-6


def yardstick(robot, repeat: int = 15) -> float:
    """F [s]: the median time of 41 calls of computeRNEADerivatives at random states."""
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    states = [
        (pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq)),
         rng.standard_normal(model.nv), rng.standard_normal(model.nv))
        for _ in range(41)
    ]  # fmt: skip
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(10):
            for q, v, a in states:
                pin.computeRNEADerivatives(model, data, q, v, a)
        times.append((time.perf_counter() - t0) / 10)
    return float(np.median(times))


def timed(fn, repeat: int):
    """(the last result, the median wall time [s]) of ``repeat`` calls."""
    out, times = None, []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))


def replanning_rows(robot, repeat: int = 3) -> dict:
    """The cold and warm solves of :data:`PAIRS`, with F measured in between."""
    F = yardstick(robot)
    neighbours = {}
    for base in (BASE, LOW):
        sol, t = timed(lambda b=base: rp.solve(rp.stair_problem(robot, **b), robot), repeat)
        neighbours[tuple(base.items())] = sol
    rows = []
    for base, change in PAIRS:
        nb = neighbours[tuple(base.items())]
        problem = rp.stair_problem(robot, **{**base, **change})
        cold, t_cold = timed(lambda p=problem: rp.solve(p, robot), repeat)
        warm, t_warm = timed(lambda p=problem, n=nb: rp.solve(p, robot, initial=n), repeat)
        same = (
            warm.success == cold.success
            and abs(warm.cost - cold.cost) <= SAME_OPTIMUM * abs(cold.cost)
            and "warm re-solve" in warm.message
            and "solved cold" not in warm.message
        )
        rows.append(
            {
                "from": base,
                "change": change,
                "cold": {"s": t_cold, "F": t_cold / F, "cost": cold.cost,
                         "success": cold.success, "iterations": cold.iterations,
                         "evaluations": cold.evaluations},
                "warm": {"s": t_warm, "F": t_warm / F, "cost": warm.cost,
                         "success": warm.success, "iterations": warm.iterations,
                         "evaluations": warm.evaluations, "message": warm.message},
                "same_optimum": bool(same),
            }
        )  # fmt: skip
    warm_F = [r["warm"]["F"] for r in rows]
    return {
        "F_s": F,
        "pairs": rows,
        "warm_median_F": float(np.median(warm_F)),
        "warm_worst_F": float(np.max(warm_F)),
        "cold_median_F": float(np.median([r["cold"]["F"] for r in rows])),
        "same_optimum": int(sum(r["same_optimum"] for r in rows)),
    }


def print_rows(out: dict) -> None:
    F = out["F_s"]
    print(f"F = {F * 1e3:.3f} ms (41 x computeRNEADerivatives, median)")
    print(f"{'pair':28s} {'cold F':>8s} {'cold s':>7s} {'warm F':>8s} {'warm s':>7s} "
          f"{'it':>4s} {'J cold':>11s} {'J warm':>11s}  same")  # fmt: skip
    for r in out["pairs"]:
        name = ", ".join(f"{k} {v:g}" for k, v in r["change"].items())
        name += f" (from {r['from']['rise']:g} m)"
        c, w = r["cold"], r["warm"]
        print(f"{name:28s} {c['F']:8.0f} {c['s']:7.3f} {w['F']:8.0f} {w['s']:7.3f} "
              f"{w['iterations']:4d} {c['cost']:11.4f} {w['cost']:11.4f}  "
              f"{'yes' if r['same_optimum'] else 'NO'}")  # fmt: skip
    print(
        f"warm: median {out['warm_median_F']:.0f} F, worst {out['warm_worst_F']:.0f} F; cold "
        f"median {out['cold_median_F']:.0f} F; the cold optimum reached warm in "
        f"{out['same_optimum']} of {len(out['pairs'])} pairs"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "results.json")
    args = ap.parse_args(argv)
    robot = rp.load_rabbit()
    out = replanning_rows(robot, args.repeat)
    print_rows(out)
    data = json.loads(args.json.read_text()) if args.json.exists() else {}
    data["replanning"] = out
    args.json.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
