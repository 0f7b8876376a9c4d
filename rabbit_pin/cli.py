"""Command line: ``rabbit-pin SUBCOMMAND ...``.

``main(argv) -> int`` is what tests call; ``run()`` is the console-script entry point.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .errors import RabbitPinError


def _step_arguments(p: argparse.ArgumentParser, rise: float) -> None:
    p.add_argument("--rise", type=float, default=rise, help=f"step rise h [m] (default {rise})")
    p.add_argument("--tread", type=float, default=0.4, help="tread width w [m] (default 0.4)")
    p.add_argument("--duration", type=float, default=0.5, help="step duration T [s]")
    p.add_argument("--degree", type=int, default=4, help="polynomial degree n (default 4)")
    p.add_argument("--mu", type=float, default=0.69, help="friction available (default 0.69)")
    p.add_argument("--torque", type=float, default=150.0, help="torque limit [N m]")
    p.add_argument("--speed", type=float, default=10.0, help="speed limit [rad/s]")
    p.add_argument("--tau-v", type=float, default=1.0, help="|tau_v| bound at samples [N m]")
    p.add_argument("--clearance", type=float, default=0.02, help="swing-leg clearance [m]")
    p.add_argument(
        "--clearance-ramp", type=float, default=0.1, help="clearance ramp, fraction of T"
    )
    p.add_argument(
        "--torso-lean",
        type=float,
        default=None,
        help="boundary posture: torso lean from vertical [rad] (default 0.1745)",
    )
    p.add_argument(
        "--hip-back",
        type=float,
        default=None,
        help="boundary posture: hip behind the stance foot at lift-off, fraction of the tread "
        "(default 0.61 climbing, 0.5 otherwise)",
    )
    p.add_argument(
        "--knee-bend",
        type=float,
        default=None,
        help="boundary posture: knee bend of the more stretched leg [rad] (default 0)",
    )
    p.add_argument(
        "--dense-factor",
        type=int,
        default=10,
        help="metrics grid = this many times finer than the samples (default 10)",
    )
    p.add_argument("--samples", type=int, default=41, help="constraint samples (default 41)")
    p.add_argument(
        "--zero-dynamics",
        choices=("bound", "collocation"),
        default="bound",
        help="tau_v bounded at the samples, or = 0 at collocation points",
    )
    p.add_argument("--solver", choices=("trust-constr", "SLSQP"), default="trust-constr")
    p.add_argument("--maxiter", type=int, default=3000, help="iteration limit per round")
    p.add_argument(
        "--starts",
        type=int,
        default=1,
        metavar="N",
        help="multi-start: the best of N local solves (the usual guess, then seeded random "
        "starts around the straight line) starts the rounds (default 1: the usual guess only)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts (default 0)")
    p.add_argument("--output", "-o", default="out", help="directory for solution.json + PNGs")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", "-q", action="store_true", help="no per-iteration progress")


def get_argument_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rabbit-pin",
        description="Optimal stair-climbing gaits for planar under-actuated bipeds (RABBIT).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    info = sub.add_parser("info", help="load a biped URDF and print its model summary")
    info.add_argument("--urdf", default=None, help="URDF path (default: the built-in RABBIT)")
    climb = sub.add_parser("climb", help="optimize one step up the stairs (default: the paper's)")
    _step_arguments(climb, 0.2)
    descend = sub.add_parser("descend", help="optimize one step down 20 cm stairs")
    _step_arguments(descend, -0.2)
    walk = sub.add_parser("walk", help="optimize one step on level ground")
    _step_arguments(walk, 0.0)
    for p in (climb, descend, walk):
        p.add_argument(
            "--html",
            metavar="FILE",
            default=None,
            help="also write a self-contained offline HTML replay",
        )
    view = sub.add_parser(
        "view", help="replay a solved gait in the browser (Meshcat on 127.0.0.1 only)"
    )
    view.add_argument("dir", metavar="DIR", help="folder written by climb/descend/walk")
    view.add_argument(
        "--html",
        metavar="FILE",
        default=None,
        help="write one self-contained offline HTML file instead of serving live",
    )
    view.add_argument("--steps", type=int, default=5, metavar="K", help="stairs (default 5)")
    view.add_argument("--port", type=int, default=None, help="port of the live page")
    return parser


def _info(args: argparse.Namespace) -> int:
    from .robot import load_rabbit

    print(load_rabbit(args.urdf).summary())
    return 0


def _problem(args: argparse.Namespace, robot):
    from .problem import ClimbProblem, Limits, stair_problem
    from .stairs import Stairs

    limits = Limits(
        torque=args.torque,
        speed=args.speed,
        mu=args.mu,
        tau_v=args.tau_v,
        clearance=args.clearance,
        clearance_ramp=args.clearance_ramp,
    )
    common = dict(
        duration=args.duration,
        degree=args.degree,
        limits=limits,
        samples=args.samples,
        zero_dynamics=args.zero_dynamics,
        dense_factor=args.dense_factor,
    )
    posture = {
        k: v
        for k, v in (
            ("torso_lean", args.torso_lean),
            ("hip_back", args.hip_back),
            ("knee_bend", args.knee_bend),
        )
        if v is not None
    }
    if args.rise == 0.2 and args.tread == 0.4 and not posture:  # the paper's: Table 2 ends
        return ClimbProblem(stairs=Stairs(args.tread, args.rise), **common)
    return stair_problem(robot, rise=args.rise, tread=args.tread, **posture, **common)


def _step(args: argparse.Namespace) -> int:
    from .plots import write_figures
    from .robot import load_rabbit
    from .solve import solve

    robot = load_rabbit()
    problem = _problem(args, robot)
    print(
        f"rabbit-pin {args.command}: rise {problem.stairs.rise} m, tread {problem.stairs.tread} m,"
        f" T {problem.duration} s, degree {problem.degree}, solver {args.solver}"
    )

    def progress(e: dict) -> None:
        if not args.quiet and (e["iteration"] % 50 == 1):
            print(
                f"  round {e['round']} iter {e['iteration']:5d}  cost {e['cost']:12.6g}  "
                f"violation {e['violation']:.2e}",
                flush=True,
            )

    sol = solve(
        problem,
        robot,
        solver=args.solver,
        maxiter=args.maxiter,
        progress=progress,
        starts=args.starts,
        seed=args.seed,
    )
    for rec in sol.solver["starts"]:
        print(
            f"  start {rec['start']:3d}: cost {rec['cost']:12.6g}  violation "
            f"{rec['violation']:.2e}  {'feasible' if rec['feasible'] else 'infeasible'}  "
            f"({rec['time']:.1f} s)"
        )
    out = Path(args.output)
    path = sol.save(out)
    print(sol.table())
    print(f"wrote {path}")
    if not args.no_figures:
        for p in write_figures(robot, sol, out):
            print(f"wrote {p}")
    if args.html:
        from .viewer import write_replay_html

        st = problem.stairs
        html = write_replay_html(
            robot, sol.t, sol.q, problem.stance, st.rise, st.tread, 5, args.html
        )
        print(f"wrote {html}")
    if not sol.success:
        print(f"rabbit-pin {args.command}: FAILED: {sol.message}", file=sys.stderr)
        return 2
    print(f"rabbit-pin {args.command}: feasible optimum ({sol.message})")
    return 0


def _view(args: argparse.Namespace) -> int:
    from .robot import load_rabbit
    from .solve import Solution
    from .viewer import serve_replay, write_replay_html

    sol = Solution.load(args.dir)
    robot = load_rabbit()
    st, stance = sol.problem.stairs, sol.problem.stance
    if args.html:
        path = write_replay_html(
            robot, sol.t, sol.q, stance, st.rise, st.tread, args.steps, args.html
        )
        print(f"wrote {path}")
    else:
        serve_replay(robot, sol.t, sol.q, stance, st.rise, st.tread, args.steps, port=args.port)
    return 0


COMMANDS = {"info": _info, "climb": _step, "descend": _step, "walk": _step, "view": _view}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    args = get_argument_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except RabbitPinError as exc:
        print(f"rabbit-pin {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"rabbit-pin {args.command}: interrupted", file=sys.stderr)
        return 130


def run() -> None:
    sys.exit(main())
