"""Command line: ``rabbit-pin SUBCOMMAND ...``. It parses, prints and exits; the decisions live
in the package (defaults in the dataclasses, solver choices in the solver registry).

``main(argv) -> int`` is what tests call; ``run()`` is the console-script entry point.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from .errors import InvalidArgumentError, RabbitPinError, RobotSpecError
from .problem import ClimbProblem, Limits
from .scipy_adapters import SOLVERS

#: Exit codes: 0 success, 1 bad input (one line on stderr), 2 the run itself failed.
EXIT_FAILED = 2


def _default(cls, name: str):
    """A dataclass field's default (for the help text)."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    return f.default if f.default is not dataclasses.MISSING else f.default_factory()


def _robot_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--robot",
        default=None,
        metavar="NAME_OR_URDF",
        help="'rabbit' (default), 'bolt', a URDF path or a robot spec TOML",
    )
    p.add_argument(
        "--spec", default=None, metavar="FILE", help="robot spec TOML: legs, feet, locked joints"
    )


def _load_robot(args: argparse.Namespace, default: str = "rabbit"):
    from .model import load_biped

    if args.robot is None:
        source = args.spec if args.spec is not None else default
        return load_biped(source)
    return load_biped(args.robot, spec=args.spec)


def _limit_arguments(p: argparse.ArgumentParser) -> None:
    helps = {
        "torque": ("torque limit [N m]", "the URDF's smallest effort"),
        "speed": ("speed limit on every dq_i [rad/s]", "the URDF's smallest velocity"),
        "mu": ("friction available", None),
        "tau_v": ("|tau_v| bound at the samples [N m]", None),
        "normal_force": ("minimum F_z [N]", None),
        "clearance": ("swing-tibia clearance [m]", None),
        "clearance_ramp": ("clearance ramp at lift-off and touch-down, fraction of T", None),
    }
    for name, (text, source) in helps.items():
        default = source or f"{_default(Limits, name)}, or the robot spec's [limits]"
        p.add_argument(
            f"--{name.replace('_', '-')}",
            type=float,
            default=None,
            help=f"{text} (default {default})",
        )


def _step_arguments(p: argparse.ArgumentParser, rise: float) -> None:
    _robot_arguments(p)
    p.add_argument("--rise", type=float, default=rise, help=f"step rise h [m] (default {rise})")
    p.add_argument("--tread", type=float, default=0.4, help="tread width w [m] (default 0.4)")
    for name, text in (("duration", "step duration T [s]"), ("degree", "polynomial degree n")):
        kind = int if name == "degree" else float
        p.add_argument(
            f"--{name}",
            type=kind,
            default=_default(ClimbProblem, name),
            help=f"{text} (default {_default(ClimbProblem, name)})",
        )
    _limit_arguments(p)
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
    for name, text in (
        ("dense_factor", "metrics grid = this many times finer than the samples"),
        ("samples", "constraint samples"),
    ):
        p.add_argument(
            f"--{name.replace('_', '-')}",
            type=int,
            default=_default(ClimbProblem, name),
            help=f"{text} (default {_default(ClimbProblem, name)})",
        )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--zero-dynamics",
        choices=("bound", "collocation", "exact"),
        default=None,
        help="tau_v bounded at the samples (default), = 0 at collocation points, or exact "
        "(virtual constraints in a phase variable)",
    )
    mode.add_argument(
        "--exact",
        action="store_const",
        const="exact",
        dest="zero_dynamics",
        help="same as --zero-dynamics exact: tau_v = 0 along the whole step (degree = Bezier "
        "degree; periodic unless --no-periodic)",
    )
    per = p.add_mutually_exclusive_group()
    per.add_argument(
        "--periodic",
        action="store_const",
        const=True,
        default=None,
        help="the step repeats through the impact: dq(0) = impact(q(T), dq(T)).dq (default "
        "for --exact)",
    )
    per.add_argument("--no-periodic", action="store_const", const=False, dest="periodic")
    _solve_arguments(p)
    p.add_argument(
        "--starts",
        type=int,
        default=None,
        metavar="N",
        help="multi-start: the best of N local solves (deterministic bent straight lines, then "
        "seeded random starts), run in parallel (default 2; 1: a single start from the "
        "least-squares initial guess)",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="processes for the starts (default: cores)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts (default 0)")
    p.add_argument(
        "--output", "-o", default="out", help="directory for solution.json + PNGs (default out)"
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", "-q", action="store_true", help="no per-iteration progress")
    p.add_argument(
        "--html", metavar="FILE", default=None, help="also write a self-contained offline replay"
    )
    p.add_argument("--report", action="store_true", help="also write OUTPUT/report.html")


def _solve_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--solver",
        choices=tuple(SOLVERS),
        default="trust-constr",
        help="the optimizer: scipy's trust-region interior point or SLSQP (default trust-constr)",
    )
    p.add_argument(
        "--maxiter", type=int, default=3000, help="iteration limit per round (default 3000)"
    )


def _sweep_parser(sub) -> None:
    from .sweep import DEFAULTS

    sweep = sub.add_parser(
        "sweep",
        help="solve every point of a parameter grid (local processes or a Dask cluster)",
        description="Gait atlas: one solve per grid point; resumable (rerun to continue).",
    )
    for axis, default in DEFAULTS.items():
        sweep.add_argument(
            f"--{axis}",
            default=str(default),
            metavar="A:B:N",
            help=f"N values from A to B, or one value (default {default})",
        )
    sweep.add_argument("--robot", default="rabbit", help="robot (default rabbit)")
    _solve_arguments(sweep)
    for name, text in (("samples", "constraint samples"), ("dense_factor", "metrics grid")):
        sweep.add_argument(
            f"--{name.replace('_', '-')}",
            type=int,
            default=_default(ClimbProblem, name),
            help=f"{text} (default {_default(ClimbProblem, name)})",
        )
    sweep.add_argument(
        "--timeout", type=float, default=300.0, help="wall-time limit per point [s] (default 300)"
    )
    sweep.add_argument(
        "--workers", type=int, default=None, help="local processes (default: all cores)"
    )
    sweep.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on an existing Dask cluster (tcp://HOST:PORT; needs rabbit-pin[cluster])",
    )
    sweep.add_argument(
        "--axes", default=None, metavar="X,Y", help="the two axes of the map (default: varied)"
    )
    sweep.add_argument("--output", "-o", default="atlas", help="directory (default atlas)")
    sweep.add_argument("--quiet", "-q", action="store_true", help="no progress bar")


def get_argument_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rabbit-pin",
        description="Optimal stair-climbing gaits for planar under-actuated bipeds (RABBIT).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    info = sub.add_parser("info", help="load a biped URDF and print its model summary")
    info.add_argument("--urdf", default=None, help="URDF path (default: the built-in RABBIT)")
    _robot_arguments(info)
    for name, rise, text in (
        ("climb", 0.2, "optimize one step up the stairs (default: the paper's)"),
        ("descend", -0.2, "optimize one step down 20 cm stairs"),
        ("walk", 0.0, "optimize one step on level ground"),
    ):
        _step_arguments(sub.add_parser(name, help=text), rise)
    _sweep_parser(sub)
    report = sub.add_parser("report", help="write one self-contained offline HTML report")
    report.add_argument("dir", metavar="DIR", help="folder with solution.json, or a sweep's")
    report.add_argument(
        "--html", metavar="FILE", default=None, help="where (default DIR/report.html)"
    )
    sim = sub.add_parser(
        "simulate",
        help="closed-loop hybrid simulation of a solved gait up a flight of stairs",
        description="Track DIR/solution.json with input-output linearization (torques "
        "saturated), impacts at touch-down, and print the Poincare return map's eigenvalues.",
    )
    sim.add_argument("dir", metavar="DIR", help="folder with solution.json")
    sim.add_argument("--stairs", type=int, default=10, help="steps to climb (default 10)")
    sim.add_argument(
        "--perturb",
        type=float,
        default=0.0,
        metavar="DQ1",
        help="push: add DQ1 [rad/s] to the stance tibia's initial angular velocity (default 0)",
    )
    sim.add_argument(
        "--omega", type=float, default=20.0, help="output-dynamics bandwidth [rad/s] (default 20)"
    )
    sim.add_argument("--no-poincare", action="store_true", help="skip the return-map analysis")
    sim.add_argument(
        "--engine",
        choices=("rigid", "mujoco"),
        default="rigid",
        help="rigid: this package's hybrid model (default); mujoco: MuJoCo's soft contacts",
    )
    _robot_arguments(sim)
    sim.add_argument(
        "--output", "-o", default=None, help="where to write simulation.json (default DIR)"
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
    view.add_argument("--port", type=int, default=None, help="port of the live page (default: any)")
    view.add_argument(
        "--simulation",
        action="store_true",
        help="replay DIR/simulation.json (written by simulate) instead of the solution",
    )
    _robot_arguments(view)
    return parser


def _info(args: argparse.Namespace) -> int:
    if args.urdf is not None and args.robot is None:
        args.robot = args.urdf
    print(_load_robot(args).summary())
    return 0


def _problem(args: argparse.Namespace, robot):
    from .problem import limits_for, stair_problem

    limits = limits_for(
        robot,
        **{
            name: getattr(args, name)
            for name in ("torque", "speed", "mu", "tau_v", "normal_force", "clearance")
        },
        clearance_ramp=args.clearance_ramp,
    )
    return stair_problem(
        robot,
        rise=args.rise,
        tread=args.tread,
        torso_lean=args.torso_lean,
        hip_back=args.hip_back,
        knee_bend=args.knee_bend,
        periodic=args.periodic,
        duration=args.duration,
        degree=args.degree,
        limits=limits,
        samples=args.samples,
        zero_dynamics=args.zero_dynamics or "bound",
        dense_factor=args.dense_factor,
    )


def _step(args: argparse.Namespace) -> int:
    from .plots import write_figures
    from .solve import solve

    robot = _load_robot(args)
    problem = _problem(args, robot)
    print(
        f"rabbit-pin {args.command}: robot {robot.name}, rise {problem.stairs.rise} m, "
        f"tread {problem.stairs.tread} m,"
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
        workers=args.workers,
    )
    for rec in sol.solver.get("starts", []):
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
    if args.report:
        from .report import write_report

        print(f"wrote {write_report(out, robot=robot)}")
    if not sol.success:
        print(f"rabbit-pin {args.command}: FAILED: {sol.message}", file=sys.stderr)
        return EXIT_FAILED
    print(f"rabbit-pin {args.command}: feasible optimum ({sol.message})")
    return 0


def _print_steps(reports) -> None:
    print(
        f"{'step':>4} {'ok':>3} {'t_td [s]':>9} {'x_td, z_td [m]':>16} {'|y| max':>8} "
        f"{'|u| max':>8} {'mu req':>7} {'clear [m]':>9} {'imp mu':>7} {'lift [m/s]':>10} flags"
    )
    for r in reports:
        x, z = r.touchdown_position
        print(
            f"{r.step:>4} {'yes' if r.ok else 'no':>3} {r.touchdown_time:9.4f} "
            f"{x:7.4f}, {z:7.4f} {r.max_tracking_error:8.2e} {r.max_torque:8.2f} "
            f"{r.max_friction:7.3f} {r.min_clearance:9.4f} {r.impact_friction:7.3f} "
            f"{r.liftoff_speed:10.3f} {' '.join(r.flags)}"
        )


def _simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from .model import other_leg
    from .simulate import Simulator, stability, write_simulation
    from .solution import Solution

    if args.stairs < 1:
        raise InvalidArgumentError(f"--stairs {args.stairs}; expected at least 1")
    if not np.isfinite(args.perturb):
        raise InvalidArgumentError(f"--perturb {args.perturb}; expected a finite push [rad/s]")
    sol = Solution.load(args.dir)
    robot = _solution_robot(args, sol, args.dir)
    if args.engine == "mujoco":
        from .mujoco import run_cli

        return run_cli(args, robot, sol)
    sim = Simulator(robot, sol, omega=args.omega)
    push = np.array([args.perturb, 0, 0, 0, 0], dtype=float)
    print(
        f"rabbit-pin simulate: {args.dir} ({sim.ref.kind}), {args.stairs} stairs, push "
        f"{args.perturb:g} rad/s, bandwidth {args.omega:g} rad/s",
        flush=True,
    )
    reports, samples, states = sim.run(args.stairs, push)
    _print_steps(reports)
    last = reports[-1]
    if last.ending != "touchdown":
        print(
            f"step {last.step} ended in {last.ending} at t = {last.end_time:.4f} s, grf = "
            f"({last.end_grf[0]:.1f}, {last.end_grf[1]:.1f}) N: the run stops there"
        )
    climbed = sum(r.touchdown for r in reports)
    clean = all(r.ok for r in reports) and len(reports) == args.stairs
    dist = [float(np.abs(np.concatenate(s) - np.concatenate(states[-1])).max()) for s in states]
    extra = {
        "solution": str(Path(args.dir) / "solution.json"),
        "push": args.perturb,
        "omega": args.omega,
        "climbed": climbed,
        "clean": clean,
        "distance_to_last_state": dist,
    }
    if not args.no_poincare and all(r.ok for r in reports) and len(states) >= 2:
        stance = sol.problem.stance if len(states) % 2 == 1 else other_leg(sol.problem.stance)
        try:
            extra["poincare"] = st = stability(sim, states, stance)
        except RabbitPinError as exc:
            print(f"Poincare map: {exc}")
        else:
            mags = sorted((abs(complex(*e)) for e in st["eigenvalues"]), reverse=True)
            print(
                "Poincare return map at the last post-impact state (|P(x) - x| = "
                f"{st['fixed_point_residual']:.2e}): |eigenvalues| = "
                + ", ".join(f"{m:.3g}" for m in mags)
            )
            print(
                "  stable (all |eigenvalues| < 1)"
                if st["stable"]
                else "  NOT stable: an eigenvalue has magnitude >= 1"
            )
    path = write_simulation(args.output or args.dir, robot.model.name, reports, samples, extra)
    print(f"wrote {path}")
    if not clean:
        bad = next((r for r in reports if not r.ok), None)
        why = "it stopped early" if bad is None else f"step {bad.step} failed"
        print(f"rabbit-pin simulate: the climb was not clean: {why}", file=sys.stderr)
        return EXIT_FAILED
    print(f"rabbit-pin simulate: climbed {climbed} stairs, no slip, no scuff, valid impacts")
    return 0


def _solution_robot(args: argparse.Namespace, sol, where) -> object:
    """The robot a solution was solved for: built in by name, else --robot/--spec."""
    from .model.spec import BUILTIN_ROBOTS

    if args.robot is None and args.spec is None:
        if sol.robot not in BUILTIN_ROBOTS:
            raise RobotSpecError(
                where,
                f"the solution was solved for robot {sol.robot!r}, not a built-in one "
                f"{BUILTIN_ROBOTS}; expected --robot URDF_OR_SPEC",
            )
        args.robot = sol.robot
    robot = _load_robot(args)
    if robot.model.name != sol.robot:
        raise RobotSpecError(
            where,
            f"the solution was solved for robot {sol.robot!r} but --robot loads "
            f"{robot.model.name!r}; expected the same robot",
        )
    return robot


def _view(args: argparse.Namespace) -> int:
    from .solution import Solution
    from .viewer import serve_replay, write_replay_html

    if args.simulation:
        return _view_simulation(args)
    sol = Solution.load(args.dir)
    robot = _solution_robot(args, sol, args.dir)
    st, stance = sol.problem.stairs, sol.problem.stance
    if args.html:
        path = write_replay_html(
            robot, sol.t, sol.q, stance, st.rise, st.tread, args.steps, args.html
        )
        print(f"wrote {path}")
    else:
        serve_replay(robot, sol.t, sol.q, stance, st.rise, st.tread, args.steps, port=args.port)
    return 0


def _view_simulation(args: argparse.Namespace) -> int:
    from .simulate import read_simulation
    from .solution import Solution
    from .viewer import Viewer, simulation_frames

    data, solution_path = read_simulation(args.dir)
    sol = Solution.load(solution_path)
    robot = _solution_robot(args, sol, Path(args.dir) / "simulation.json")
    times, frames = simulation_frames(robot, data["samples"])
    st = sol.problem.stairs
    with Viewer(robot, port=args.port) as v:
        v.set_scene(frames, st.rise, st.tread)
        if args.html:
            v.record(times, frames, loop=True)
            print(f"wrote {v.write_html(args.html)}")
        else:
            print(f"Meshcat replay at {v.url}  (Ctrl-C to stop)", flush=True)
            try:
                v.play(times, frames, loop=True, realtime=True)
            except KeyboardInterrupt:
                pass
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from .model import load_biped
    from .sweep import (
        AXES,
        SweepSpec,
        executor_for,
        parse_range,
        plot_atlas,
        run_sweep,
        text_progress,
    )

    axes = {a: parse_range(getattr(args, a), a) for a in AXES}
    map_axes = None
    if args.axes:
        map_axes = tuple(args.axes.split(","))
        if len(map_axes) != 2 or any(a not in AXES for a in map_axes):
            raise InvalidArgumentError(
                f"--axes {args.axes!r}: expected two of {AXES}, e.g. rise,duration"
            )
    spec = SweepSpec(
        axes=axes,
        robot=args.robot,
        solver=args.solver,
        samples=args.samples,
        dense_factor=args.dense_factor,
        maxiter=args.maxiter,
        timeout=args.timeout,
    )
    load_biped(args.robot)  # a bad robot fails here, in one line, not on every worker
    n = len(spec.points())
    start = time.perf_counter()
    with executor_for(args.scheduler) as executor:
        where = f"Dask at {args.scheduler}" if executor else f"{args.workers or 'all'} local cores"
        print(f"rabbit-pin sweep: {n} points on {where} -> {args.output}", flush=True)
        try:
            rows = run_sweep(
                spec,
                args.output,
                executor=executor,
                workers=args.workers,
                progress=None if args.quiet else text_progress(),
            )
        except KeyboardInterrupt:
            print(
                f"\nrabbit-pin sweep: interrupted; finished points are in {args.output}/"
                "rows.jsonl, rerun the same command to resume",
                file=sys.stderr,
            )
            return 130
    fig = plot_atlas(spec, rows, Path(args.output) / "atlas.png", map_axes)
    ok = sum(r["success"] for r in rows)
    print(
        f"rabbit-pin sweep: {ok} of {len(rows)} points feasible, {time.perf_counter() - start:.1f}"
        f" s; wrote {Path(args.output) / 'atlas.csv'}, {fig}"
    )
    return 0


def _report(args: argparse.Namespace) -> int:
    from .report import write_report

    print(f"wrote {write_report(args.dir, args.html)}")
    return 0


COMMANDS = {
    "info": _info,
    "climb": _step,
    "descend": _step,
    "walk": _step,
    "view": _view,
    "sweep": _sweep,
    "simulate": _simulate,
    "report": _report,
}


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


if __name__ == "__main__":
    run()
