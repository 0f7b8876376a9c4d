"""tau_v residual against the polynomial degree on the paper's climb (README table).

    python benchmarks/tau_v_degree.py DEGREE EPS [EPS ...]

Solves ClimbProblem(degree=DEGREE, limits=Limits(tau_v=EPS)) for each EPS in turn, each
warm-started from the previous successful solution (3000 iterations per round), and prints
one JSON line per solve.
"""

from __future__ import annotations

import json
import sys

import rabbit_pin as rp
from rabbit_pin import solve
from rabbit_pin.problem import ClimbProblem, Limits


def main(argv: list[str]) -> int:
    degree, eps_list = int(argv[0]), [float(e) for e in argv[1:]]
    robot, initial = rp.load_rabbit(), None
    for eps in eps_list:
        problem = ClimbProblem(degree=degree, limits=Limits(tau_v=eps))
        sol = solve(problem, robot, initial=initial, maxiter=3000)
        m = sol.metrics
        row = {
            "degree": degree,
            "eps": eps,
            "success": sol.success,
            "message": sol.message,
            "cost": sol.cost,
            "iterations": sol.iterations,
            "wall_s": round(sol.wall_time, 1),
            "max_abs_tau_v": m["max_abs_tau_v"],
            "max_abs_u": m["max_abs_u_all"],
            "max_violation": m["max_violation"],
        }
        print(json.dumps(row), flush=True)
        if sol.success:
            initial = sol.coefficients
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
