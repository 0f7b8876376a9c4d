"""Command line: ``rabbit-pin SUBCOMMAND ...``.

``main(argv) -> int`` is what tests call; ``run()`` is the console-script entry point.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from .errors import InvalidArgumentError, RabbitPinError, RobotSpecError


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
    from .robot import load_biped

    source = args.robot
    if source is None:
        source = args.spec if args.spec is not None else default
        spec = None
    else:
        spec = args.spec
    return load_biped(source, spec=spec)


def _step_arguments(p: argparse.ArgumentParser, rise: float) -> None:
    _robot_arguments(p)
    p.add_argument("--rise", type=float, default=rise, help=f"step rise h [m] (default {rise})")
    p.add_argument("--tread", type=float, default=0.4, help="tread width w [m] (default 0.4)")
    p.add_argument("--duration", type=float, default=0.5, help="step duration T [s]")
    p.add_argument("--degree", type=int, default=4, help="polynomial degree n (default 4)")
    p.add_argument("--mu", type=float, default=0.69, help="friction available (default 0.69)")
    p.add_argument(
        "--torque", type=float, default=None, help="torque limit [N m] (default: URDF effort)"
    )
    p.add_argument(
        "--speed", type=float, default=None, help="speed limit [rad/s] (default: URDF velocity)"
    )
    p.add_argument(
        "--tau-v", type=float, default=None, help="|tau_v| bound at samples [N m] (default 1)"
    )
    p.add_argument("--normal-force", type=float, default=None, help="minimum F_z [N] (default 10)")
    p.add_argument(
        "--clearance", type=float, default=None, help="swing-leg clearance [m] (default 0.02)"
    )
    p.add_argument(
        "--clearance-ramp", type=float, default=None, help="clearance ramp, fraction of T"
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
    p.add_argument(
        "--exact",
        action="store_true",
        help="exact zero dynamics: virtual constraints in a phase variable, tau_v = 0 along "
        "the whole step (degree = Bezier degree; implies --periodic unless --no-periodic)",
    )
    p.add_argument("--no-periodic", action="store_true", help="with --exact: not periodic")
    p.add_argument(
        "--periodic",
        action="store_true",
        help="the step repeats through the impact: dq(0) = impact(q(T), dq(T)).dq",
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
    _robot_arguments(info)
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
    sweep = sub.add_parser(
        "sweep",
        help="solve every point of a parameter grid (local processes or a Dask cluster)",
        description="Gait atlas: one solve per grid point; resumable (rerun to continue).",
    )
    for axis, default in (("rise", "0.2"), ("tread", "0.4"), ("duration", "0.5"), ("mu", "0.69")):
        sweep.add_argument(
            f"--{axis}",
            default=default,
            metavar="A:B:N",
            help=f"N values from A to B, or one value (default {default})",
        )
    sweep.add_argument("--robot", default="rabbit", help="robot (default rabbit)")
    sweep.add_argument("--solver", choices=("trust-constr", "SLSQP"), default="trust-constr")
    sweep.add_argument("--samples", type=int, default=41, help="constraint samples (default 41)")
    sweep.add_argument("--dense-factor", type=int, default=10, help="metrics grid refinement")
    sweep.add_argument("--maxiter", type=int, default=3000, help="iteration limit per round")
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
        help="push: add DQ1 [rad/s] to the stance tibia's initial angular velocity",
    )
    sim.add_argument(
        "--omega", type=float, default=20.0, help="output-dynamics bandwidth [rad/s] (20)"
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
    view.add_argument("--port", type=int, default=None, help="port of the live page")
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
    from .problem import ClimbProblem, limits_for, stair_problem
    from .stairs import Stairs

    limits = limits_for(
        robot,
        torque=args.torque,
        speed=args.speed,
        mu=args.mu,
        tau_v=args.tau_v,
        normal_force=args.normal_force,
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
        periodic=args.periodic or (args.exact and not args.no_periodic),
    )
    if args.exact:
        common["zero_dynamics"] = "exact"
    posture = {
        k: v
        for k, v in (
            ("torso_lean", args.torso_lean),
            ("hip_back", args.hip_back),
            ("knee_bend", args.knee_bend),
        )
        if v is not None
    }
    if robot.name == "rabbit" and args.rise == 0.2 and args.tread == 0.4 and not posture:
        # the paper's climb: Table 2's ends
        return ClimbProblem(stairs=Stairs(args.tread, args.rise), **common)
    return stair_problem(robot, rise=args.rise, tread=args.tread, **posture, **common)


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
    if not sol.success:
        print(f"rabbit-pin {args.command}: FAILED: {sol.message}", file=sys.stderr)
        return 2
    print(f"rabbit-pin {args.command}: feasible optimum ({sol.message})")
    return 0


def _simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from .robot import other_leg
    from .simulate import Simulator, write_simulation
    from .solve import Solution

    if args.stairs < 1:
        raise InvalidArgumentError(f"--stairs {args.stairs}; expected at least 1")
    sol = Solution.load(args.dir)
    robot = _solution_robot(args, sol, args.dir)
    if args.engine == "mujoco":
        from .mujoco_engine import run_cli

        return run_cli(args, robot, sol)
    sim = Simulator(robot, sol, omega=args.omega)
    push = np.array([args.perturb, 0, 0, 0, 0], dtype=float)
    print(
        f"rabbit-pin simulate: {args.dir} ({sim.ref.kind}), {args.stairs} stairs, push "
        f"{args.perturb:g} rad/s, bandwidth {args.omega:g} rad/s",
        flush=True,
    )
    reports, samples, states = sim.run(args.stairs, push)
    head = (
        f"{'step':>4} {'ok':>3} {'t_td [s]':>9} {'x_td, z_td [m]':>16} {'|y| max':>8} "
        f"{'|u| max':>8} {'mu req':>7} {'clear [m]':>9} {'imp mu':>7} {'lift [m/s]':>10} flags"
    )
    print(head)
    for r in reports:
        flags = [
            n
            for n, f in (
                ("no-touchdown", r.ending == "no-touchdown"),
                ("scuff", r.scuffed),
                ("slip", r.ending == "slip" or (r.slipped and r.ending != "flight")),
                ("flight", r.ending == "flight"),
                ("bad-impact", r.ending == "bad-impact"),
                ("saturated", r.saturated),
            )
            if f
        ]
        x, z = r.touchdown_position
        print(
            f"{r.step:>4} {'yes' if r.ok else 'no':>3} {r.touchdown_time:9.4f} "
            f"{x:7.4f}, {z:7.4f} {r.max_tracking_error:8.2e} {r.max_torque:8.2f} "
            f"{r.max_friction:7.3f} {r.min_clearance:9.4f} {r.impact_friction:7.3f} "
            f"{r.liftoff_speed:10.3f} {' '.join(flags)}"
        )
    last = reports[-1]
    if last.ending != "touchdown":
        print(
            f"step {last.step} ended in {last.ending} at t = {last.end_time:.4f} s, grf = "
            f"({last.end_grf[0]:.1f}, {last.end_grf[1]:.1f}) N: the run stops there"
        )
    climbed = sum(r.touchdown for r in reports)
    clean = all(r.ok for r in reports) and len(reports) == args.stairs
    extra = {
        "solution": str(Path(args.dir).resolve()),
        "push": args.perturb,
        "omega": args.omega,
        "climbed": climbed,
        "clean": clean,
    }
    dist = [float(np.abs(np.concatenate(s) - np.concatenate(states[-1])).max()) for s in states]
    extra["distance_to_last_state"] = dist
    if not args.no_poincare and all(r.ok for r in reports) and len(states) >= 2:
        x_star = np.concatenate(states[-1])
        stance = sol.problem.stance if len(states) % 2 == 1 else other_leg(sol.problem.stance)
        residual = sim.return_map(x_star, stance)
        fixed = None if residual is None else float(np.abs(residual - x_star).max())
        try:
            _, eig = sim.poincare(x_star, stance)
        except RabbitPinError as exc:
            print(f"Poincare map: {exc}")
        else:
            mags = np.sort(np.abs(eig))[::-1]
            extra["poincare"] = {
                "fixed_point_residual": fixed,
                "eigenvalues": [[float(e.real), float(e.imag)] for e in eig],
                "max_abs_eigenvalue": float(mags[0]),
            }
            print(
                f"Poincare return map at the last post-impact state (|P(x) - x| = {fixed:.2e}): "
                f"|eigenvalues| = {', '.join(f'{m:.3g}' for m in mags)}"
            )
            print(
                "  stable (all |eigenvalues| < 1)"
                if mags[0] < 1.0
                else "  NOT stable: an eigenvalue has magnitude >= 1"
            )
    path = write_simulation(args.output or args.dir, robot.model.name, reports, samples, extra)
    print(f"wrote {path}")
    if not clean:
        bad = next((r for r in reports if not r.ok), None)
        why = "it stopped early" if bad is None else f"step {bad.step} failed"
        print(f"rabbit-pin simulate: the climb was not clean: {why}", file=sys.stderr)
        return 2
    print(f"rabbit-pin simulate: climbed {climbed} stairs, no slip, no scuff, valid impacts")
    return 0


def _solution_robot(args: argparse.Namespace, sol, where) -> object:
    """The robot a solution was solved for: built in by name, else --robot/--spec."""
    from .spec import BUILTIN_ROBOTS

    if args.robot is None and args.spec is None:
        if sol.robot not in BUILTIN_ROBOTS:
            raise RobotSpecError(
                where,
                f"the solution was solved for robot {sol.robot!r}, not a built-in one "
                f"{BUILTIN_ROBOTS}; expected --robot URDF_OR_SPEC",
            )
        args.robot = sol.robot
    return _load_robot(args)


def _view(args: argparse.Namespace) -> int:
    from .solve import Solution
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


def _sweep(args: argparse.Namespace) -> int:
    from .sweep import (
        AXES,
        SweepError,
        SweepSpec,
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
    from .robot import load_biped

    load_biped(args.robot)  # a bad robot fails here, in one line, not on every worker
    n = len(spec.points())
    executor, client = None, None
    if args.scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise SweepError("--scheduler needs Dask: pip install 'rabbit-pin[cluster]'") from None
        try:
            client = Client(args.scheduler, timeout="5s")
        except (OSError, TimeoutError) as exc:
            raise SweepError(f"cannot reach the Dask scheduler {args.scheduler}: {exc}") from None
        executor = client.get_executor()
    where = f"Dask at {args.scheduler}" if client else f"{args.workers or 'all'} local processes"
    print(f"rabbit-pin sweep: {n} points on {where} -> {args.output}", flush=True)
    start = time.perf_counter()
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
            f"\nrabbit-pin sweep: interrupted; finished points are in {args.output}/rows.jsonl, "
            "rerun the same command to resume",
            file=sys.stderr,
        )
        return 130
    finally:
        if client is not None:
            client.close()
    fig = plot_atlas(spec, rows, Path(args.output) / "atlas.png", map_axes)
    ok = sum(r["success"] for r in rows)
    print(
        f"rabbit-pin sweep: {ok} of {len(rows)} points feasible, {time.perf_counter() - start:.1f}"
        f" s; wrote {Path(args.output) / 'atlas.csv'}, {fig}"
    )
    return 0


def _view_simulation(args: argparse.Namespace) -> int:
    import json

    from .simulate import simulation_frames
    from .solve import Solution, SolutionFileError
    from .viewer import Viewer

    path = Path(args.dir) / "simulation.json"
    try:
        data = json.loads(path.read_text())
        sol_dir = data["solution"]
    except (OSError, ValueError, KeyError) as exc:
        raise SolutionFileError(f"{path}: not a readable simulation ({exc})") from None
    sol = Solution.load(sol_dir)
    st = sol.problem.stairs
    robot = _solution_robot(args, sol, path)
    times, frames = simulation_frames(robot, data)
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


COMMANDS = {
    "info": _info,
    "climb": _step,
    "descend": _step,
    "walk": _step,
    "view": _view,
    "sweep": _sweep,
    "simulate": _simulate,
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
