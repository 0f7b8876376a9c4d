"""The smoothness check of a sweep's atlas along the duration axis, with the retiming test.

    python benchmarks/atlas_smoothness.py DIR [--ratio 1.3]

For every feasible point whose cost exceeds ``ratio`` x the lower of its two duration
neighbours' costs, prints that neighbour and the cost of the neighbour's own path (its
Bernstein coefficients) run in this point's duration, with that path's worst normalized
violation: when even the neighbour's path costs more here than the point's optimum, the step in
cost is the duration's (inertial torques grow as 1/T^2 along the same path), not a worse local
optimum the neighbour could lead to.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import rabbit_pin as rp
from rabbit_pin.formulations import formulation_for
from rabbit_pin.solver.dense import dense_check
from rabbit_pin.sweep import sweep_rows


def exceptions(directory: Path, ratio: float) -> list[dict]:
    rows = list(sweep_rows(directory).values())
    robot = rp.load_rabbit()  # the atlas rows do not name the robot: RABBIT's atlas
    chains: dict = {}
    for r in rows:
        chains.setdefault((r["rise"], r["tread"], r["mu"]), []).append(r)
    out = []
    for chain in chains.values():
        chain.sort(key=lambda r: r["duration"])
        for i, r in enumerate(chain):
            near = [chain[j] for j in (i - 1, i + 1) if 0 <= j < len(chain)]
            near = [n for n in near if n["success"]]
            if not r["success"] or not near:
                continue
            nb = min(near, key=lambda n: n["cost"])
            if r["cost"] <= ratio * nb["cost"]:
                continue
            problem = rp.stair_problem(
                robot,
                rise=r["rise"],
                tread=r["tread"],
                duration=r["duration"],
                limits=rp.limits_for(robot, mu=r["mu"]),
            )
            form = formulation_for(robot, problem)
            x = form.decision(np.asarray(nb["coefficients"], dtype=float))
            out.append(
                {
                    "rise": r["rise"],
                    "duration": r["duration"],
                    "cost": r["cost"],
                    "neighbour_duration": nb["duration"],
                    "neighbour_cost": nb["cost"],
                    "retimed_cost": form.cost(x),
                    "retimed_violation": dense_check(form, x, 1e-6).worst,
                }
            )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("directory", type=Path)
    ap.add_argument("--ratio", type=float, default=1.3)
    args = ap.parse_args()
    rows = exceptions(args.directory, args.ratio)
    print(
        f"{'rise':>6} {'T':>5} {'J':>9} {'nb T':>5} {'nb J':>9} {'ratio':>6} {'retimed J':>10} "
        f"{'its violation':>14}"
    )
    for e in rows:
        print(
            f"{e['rise']:6.3f} {e['duration']:5.2f} {e['cost']:9.1f} "
            f"{e['neighbour_duration']:5.2f} {e['neighbour_cost']:9.1f} "
            f"{e['cost'] / e['neighbour_cost']:6.2f} "
            f"{e['retimed_cost']:10.1f} {e['retimed_violation']:14.3g}"
        )
    print(f"{len(rows)} points above {args.ratio:g}x the lower duration neighbour")


if __name__ == "__main__":
    main()
