"""The subcommands of ``rabbit-pin``: each parses nothing (see :mod:`.parser`), checks its
output paths before any work (:mod:`rabbit_pin.outputs`), calls the package, prints and returns
an exit code."""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

from ..errors import InvalidArgumentError, RabbitPinError, RabbitPinWarning
from ..outputs import (
    RunDirectory,
    check_kind,
    check_output_dir,
    check_output_file,
    check_replaceable,
    owned_output,
    replace_owned,
)

#: Exit codes: 0 success, 1 bad input (one line on stderr), 2 the run itself failed.
EXIT_FAILED = 2


def _load_robot(args: argparse.Namespace, default: str = "rabbit"):
    from ..model import load_biped

    if args.robot is None:
        source = args.spec if args.spec is not None else default
        return load_biped(source)
    return load_biped(args.robot, spec=args.spec)


def _info(args: argparse.Namespace) -> int:
    if args.urdf is not None and args.robot is None:
        args.robot = args.urdf
    print(_load_robot(args).summary())
    return 0


def _problem(args: argparse.Namespace, robot):
    from ..energy import require_motors
    from ..postures import stair_problem
    from ..problem import limits_for

    limits = limits_for(
        robot,
        **{
            name: getattr(args, name)
            for name in ("torque", "speed", "mu", "tau_v", "normal_force", "clearance")
        },
        clearance_ramp=args.clearance_ramp,
        torso=args.torso_range,
    )
    problem = stair_problem(
        robot,
        rise=args.rise,
        tread=args.tread,
        torso_lean=args.torso_lean,
        hip_back=args.hip_back,
        knee_bend=args.knee_bend,
        periodic=args.periodic,
        **({} if args.duration is None else {"duration": args.duration}),
        degree=args.degree,
        limits=limits,
        samples=args.samples,
        zero_dynamics=args.zero_dynamics or "bound",
        dense_factor=args.dense_factor,
        push=args.push_margin,
        free_posture=args.free_posture,
        free_duration=args.free_duration,
        foot_margin=args.foot_margin,
        speed_target=args.speed_target,
        cost=args.cost,
    )
    require_motors(robot, problem.cost)  # an electrical cost without motor data: before any work
    return problem


def _html_target(path: str) -> Path:
    """--html's file, checked (an .html path that a run of this package may replace)."""
    html = check_output_file(path, "--html", (".html",))
    check_replaceable(html, "--html")
    return html


def _step(args: argparse.Namespace) -> int:
    from ..feasibility import check_feasible
    from ..plots import write_figures
    from ..solver import solve

    check_output_dir(args.output, "the run's files", create=False)  # before the model, the solve
    check_kind(args.output, "step", args.command)
    robot = _load_robot(args)
    problem = _problem(args, robot)
    html = None if args.html is None else _html_target(args.html)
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

    check_feasible(problem, robot)  # refused before the run directory (solve checks it too)
    with RunDirectory(args.output, args.command) as run:
        sol = solve(
            problem,
            robot,
            solver=args.solver,
            maxiter=args.maxiter,
            progress=progress,
            starts=args.starts,
            seed=args.seed,
            workers=args.workers,
            sqp_first=args.sqp_first,
        )
        for rec in sol.solver.get("starts", []):
            print(
                f"  start {rec['start']:3d}: cost {rec['cost']:12.6g}  violation "
                f"{rec['violation']:.2e}  {'feasible' if rec['feasible'] else 'infeasible'}  "
                f"({rec['time']:.1f} s)"
            )
        print(sol.table())
        sol.save(run.file("solution.json"))
        keep_earlier = not sol.success and run.has_success
        if not args.no_figures and not keep_earlier:
            write_figures(robot, sol, run.stage)
        if args.report and not keep_earlier:
            from ..report import write_report

            write_report(run.stage, robot=robot)
        if not keep_earlier and (run.path / "solution.json").exists():
            print(f"rabbit-pin {args.command}: this run replaces the earlier one in {run.path}")
        for path in run.commit(sol.success):
            print(f"wrote {path}")
        if keep_earlier:
            print(
                f"rabbit-pin {args.command}: kept the earlier successful run in {run.path}; "
                f"this one is {run.path / 'solution.failed.json'}",
                file=sys.stderr,
            )
    if html is not None:
        from ..viewer import write_replay_html

        st = problem.stairs

        def write(tmp):
            write_replay_html(
                robot, sol.t, sol.q, problem.stance, st.rise, st.tread, 5, tmp,
                foot_offset=sol.problem.stairs.foot_offset,
            )  # fmt: skip

        print(f"wrote {replace_owned(html, write, '--html')}")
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

    from ..model import other_leg
    from ..simulate import Simulator, write_simulation
    from ..solution import Solution

    if args.stairs < 1:
        raise InvalidArgumentError(f"--stairs {args.stairs}; expected at least 1")
    if not np.isfinite(args.perturb):
        raise InvalidArgumentError(f"--perturb {args.perturb}; expected a finite push [rad/s]")
    sol = Solution.load(args.dir)
    robot = _solution_robot(args, sol)
    out = args.output or args.dir
    if Path(out).suffix.lower() == ".json":
        target = check_output_file(out, "simulation.json", (".json",))
    else:
        target = check_output_dir(out, "simulation.json") / "simulation.json"
    if target.resolve() == Path(sol.source).resolve():
        raise InvalidArgumentError(f"-o {out}: is the solution simulated; expected another file")
    check_replaceable(target, "simulate")  # before the simulation
    if args.engine == "mujoco":
        from ..mujoco import run_cli

        return run_cli(args, robot, sol)
    sim = Simulator(robot, sol, omega=args.omega, torque_limit=args.torque_limit, mu=args.mu)
    push = np.array([args.perturb, 0, 0, 0, 0], dtype=float)
    print(
        f"rabbit-pin simulate: {args.dir} ({sim.ref.kind}), {args.stairs} stairs, push "
        f"{args.perturb:g} rad/s, bandwidth {args.omega:g} rad/s, torque limit {sim.limit:g} N m, "
        f"friction {sim.mu:g}",
        flush=True,
    )
    from ..progress import ProgressBar

    bar = ProgressBar(args.stairs, "  stairs", enabled=not args.quiet)
    reports, samples, states = sim.run(args.stairs, push, progress=lambda done, _: bar.update(done))
    bar.close()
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
        "torque_limit": sim.limit,
        "mu": sim.mu,
        "climbed": climbed,
        "clean": clean,
        "distance_to_last_state": dist,
    }
    if not args.no_poincare and all(r.ok for r in reports) and len(states) >= 2:
        stance = sol.problem.stance if len(states) % 2 == 1 else other_leg(sol.problem.stance)
        _poincare(sim, states, stance, extra)
    path = write_simulation(out, robot, reports, samples, extra)
    print(f"wrote {path}")
    if not clean:
        bad = next((r for r in reports if not r.ok), None)
        why = "it stopped early" if bad is None else f"step {bad.step} failed"
        print(f"rabbit-pin simulate: the climb was not clean: {why}", file=sys.stderr)
        return EXIT_FAILED
    print(f"rabbit-pin simulate: climbed {climbed} stairs, no slip, no scuff, valid impacts")
    return 0


def _poincare(sim, states, stance, extra: dict) -> None:
    """The return map's eigenvalues at the last post-impact state: printed, in ``extra``."""
    from ..simulate import stability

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


def _solution_robot(args: argparse.Namespace, sol) -> object:
    """The robot a solution was solved for: --robot/--spec if given (checked against the
    solution's recorded fingerprint), else the robot the solution records (its own URDF,
    fingerprint checked; an older file: the built-in robot it names, with a warning line)."""
    if args.robot is None and args.spec is None:
        robot, note = sol.load_robot()
    else:
        robot = _load_robot(args)
        note = sol.check_robot(robot, "the")
    if note:
        print(f"rabbit-pin {args.command}: warning: {note}", file=sys.stderr)
    return robot


def _view(args: argparse.Namespace) -> int:
    from ..solution import Solution
    from ..viewer import DEFAULT_STEPS, serve_replay, write_replay_html

    if args.html is not None:
        check_output_file(args.html, "--html", (".html",))
        check_replaceable(args.html, "view --html")
    if args.simulation:
        return _view_simulation(args)
    sol = Solution.load(args.dir)
    robot = _solution_robot(args, sol)
    st, stance = sol.problem.stairs, sol.problem.stance
    steps = DEFAULT_STEPS if args.steps is None else args.steps
    if args.html:
        with owned_output(args.html, "view --html"):
            path = write_replay_html(
                robot, sol.t, sol.q, stance, st.rise, st.tread, steps, args.html,
                foot_offset=st.foot_offset,
            )  # fmt: skip
        print(f"wrote {path}")
    else:
        serve_replay(
            robot, sol.t, sol.q, stance, st.rise, st.tread, steps, port=args.port,
            foot_offset=st.foot_offset,
        )  # fmt: skip
    return 0


def _view_simulation(args: argparse.Namespace) -> int:
    from ..simulate import read_simulation
    from ..simulate.files import check_simulated_solution
    from ..solution import Solution
    from ..viewer import Viewer, simulation_frames

    data, solution_path = read_simulation(args.dir)
    where = Path(args.dir) / "simulation.json" if Path(args.dir).is_dir() else Path(args.dir)
    sol = Solution.load(solution_path)
    check_simulated_solution(data, solution_path, sol, where)
    robot = _solution_robot(args, sol)
    times, frames = simulation_frames(robot, data["samples"], args.steps)
    st = sol.problem.stairs
    with Viewer(robot, port=args.port) as v:
        v.set_scene(frames, st.rise, st.tread, st.foot_offset)
        if args.html:
            v.record(times, frames, loop=True)
            with owned_output(args.html, "view --html"):
                path = v.write_html(args.html)
            print(f"wrote {path}")
        else:
            print(f"Meshcat replay at {v.url}  (Ctrl-C to stop)", flush=True)
            try:
                v.play(times, frames, loop=True, realtime=True)
            except KeyboardInterrupt:
                pass
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from ..model import load_biped
    from ..sweep import (
        AXES,
        SweepSpec,
        executor_for,
        parse_axes,
        parse_range,
        plot_atlas,
        run_sweep,
        text_progress,
    )

    axes = {a: parse_range(getattr(args, a), a) for a in AXES}
    map_axes = parse_axes(args.axes)
    spec = SweepSpec(
        axes=axes,
        robot=args.robot,
        solver=args.solver,
        samples=args.samples,
        dense_factor=args.dense_factor,
        maxiter=args.maxiter,
        timeout=args.timeout,
        periodic=args.periodic,
        free_posture=args.free_posture,
        degree=args.degree,
    )
    load_biped(args.robot)  # a bad robot fails here, in one line, not on every worker
    check_output_dir(args.output, "the sweep", create=False)  # run_sweep creates it
    check_kind(args.output, "sweep", "the sweep")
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
    from ..report import write_report

    if args.html is not None:
        check_output_file(args.html, "the report", (".html",))
    if args.urdf is not None and args.robot is not None:
        raise InvalidArgumentError(f"--urdf {args.urdf} and --robot {args.robot}: expected one")
    args.robot = args.robot if args.urdf is None else args.urdf
    robot = None if args.robot is None and args.spec is None else _load_robot(args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RabbitPinWarning)
        path = write_report(args.dir, args.html, robot=robot)
    for w in caught:
        if issubclass(w.category, RabbitPinWarning):
            print(f"rabbit-pin report: warning: {w.message}", file=sys.stderr)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    print(f"wrote {path}")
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
