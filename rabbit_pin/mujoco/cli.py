"""``rabbit-pin simulate DIR --engine mujoco``: the engine's run, printed and written."""

from __future__ import annotations

import sys
from pathlib import Path

from rabbit_pin.simulate import write_simulation

from .model import require_mujoco
from .run import simulate_mujoco
from .steps import step_table


def run_cli(args, robot, sol) -> int:
    """``rabbit-pin simulate DIR --engine mujoco``: the table, simulation.json, exit 0 or 2.

    ``args`` has the simulate command's ``dir``, ``stairs``, ``perturb``, ``omega``,
    ``torque_limit`` and ``mu`` (None: the solution's) and ``output``. The only function of
    :mod:`rabbit_pin.mujoco` that prints.
    """
    mj = require_mujoco()
    limit = sol.problem.limits.torque if args.torque_limit is None else args.torque_limit
    mu = sol.problem.limits.mu if args.mu is None else args.mu
    print(
        f"rabbit-pin simulate: {args.dir} in MuJoCo {mj.__version__}, {args.stairs} stairs, push "
        f"{args.perturb:g} rad/s, bandwidth {args.omega:g} rad/s, torque limit {limit:g} N m, "
        f"friction {mu:g}",
        flush=True,
    )
    reports, samples, extra = simulate_mujoco(
        robot,
        sol,
        stairs=args.stairs,
        push=args.perturb,
        omega=args.omega,
        torque_limit=limit,
        mu=mu,
    )
    print(step_table(reports))
    extra = {
        **extra,
        "solution": str(Path(args.dir).resolve()),
        "push": args.perturb,
        "torque_limit": limit,
    }
    path = write_simulation(args.output or args.dir, robot, reports, samples, extra)
    print(f"wrote {path}")
    if not extra["clean"]:
        bad = reports[-1]
        print(
            f"rabbit-pin simulate: the MuJoCo climb was not clean: step {bad.step} ended in "
            f"{bad.ending} at t = {bad.end_time:.4f} s"
            + (f" with {bad.scuffs} scuff(s)" if bad.scuffs else ""),
            file=sys.stderr,
        )
        return 2
    print(f"rabbit-pin simulate: climbed {extra['climbed']} stairs in MuJoCo")
    return 0
