"""The paper's climb from Python: one optimal step up 20 x 40 cm stairs, saved as solution.json.

    python examples/paper_climb.py --output out          # the paper's climb (Table 2 postures)
    python examples/paper_climb.py --fast --output out   # the level walk instead, a few seconds

It is what ``rabbit-pin climb --output out`` does, without the figures: load RABBIT, build the
problem, solve, print the metrics beside the limits, save. Exit status 0 when the step is a
feasible optimum (``Solution.success``), 1 otherwise. ``RABBIT_PIN_FAST=1`` is the same as
``--fast``. Then: ``rabbit-pin report out`` (HTML page), ``rabbit-pin view out`` (3D replay).
"""

from __future__ import annotations

import argparse
import os

import rabbit_pin as rp


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", "-o", default="out", help="directory for solution.json")
    ap.add_argument("--fast", action="store_true", help="the level walk, fewer iterations")
    ap.add_argument("--starts", type=int, default=1, help="multi-start (default 1)")
    args = ap.parse_args(argv)
    fast = args.fast or os.environ.get("RABBIT_PIN_FAST") == "1"

    robot = rp.load_rabbit()
    if fast:  # level ground: computed boundary postures, converges in ~100 iterations
        problem = rp.stair_problem(robot, rise=0.0, tread=0.4)
    else:  # the paper's stairs: stair_problem returns Table 2's boundary postures for them
        problem = rp.stair_problem(robot, rise=0.2, tread=0.4)
    print(
        f"solving: rise {problem.stairs.rise} m, tread {problem.stairs.tread} m, "
        f"T = {problem.duration} s, degree {problem.degree}"
    )
    sol = rp.solve(problem, robot, maxiter=500 if fast else 2000, starts=args.starts)
    print(sol.table())
    print(sol.message)
    path = sol.save(args.output)
    print(f"wrote {path}")
    return 0 if sol.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
