"""The argument parser of ``rabbit-pin``: every option, its type (checked here, so a value that
makes no sense is refused in one line before any work) and its default (read from the
dataclasses, shown by ``--help``)."""

from __future__ import annotations

import argparse
import dataclasses

from ..energy import COSTS
from ..problem import ClimbProblem, Limits
from ..simulate.rigid import MAX_OMEGA, MAX_PUSH, MAX_STAIRS
from ..solver import SOLVERS
from ..viewer.frames import DEFAULT_STEPS, MAX_STEPS
from .values import (
    ArgumentError,
    Parser,
    at_most,
    finite,
    nonempty,
    nonnegative_int,
    port,
    positive,
    positive_int,
    value_range,
    within,
)

__all__ = ["ArgumentError", "get_argument_parser"]


def _default(cls, name: str):
    """A dataclass field's default (for the help text)."""
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    return f.default if f.default is not dataclasses.MISSING else f.default_factory()


def _robot_arguments(p: argparse.ArgumentParser, urdf: bool = False) -> None:
    """--robot and --spec (and with ``urdf``, --urdf: another name for --robot, not with it)."""
    robot = p.add_mutually_exclusive_group() if urdf else p
    if urdf:
        robot.add_argument(
            "--urdf",
            type=nonempty("a URDF path"),
            default=None,
            help="URDF path (default: the built-in RABBIT); or --robot",
        )
    robot.add_argument(
        "--robot",
        type=nonempty("a robot name or path"),
        default=None,
        metavar="NAME_OR_URDF",
        help="'rabbit' (default), 'bolt', a URDF path or a robot spec TOML",
    )
    p.add_argument(
        "--spec", default=None, metavar="FILE", help="robot spec TOML: legs, feet, locked joints"
    )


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
            type=finite,
            default=None,
            help=f"{text} (default {default})",
        )


def _step_arguments(p: argparse.ArgumentParser, rise: float) -> None:
    _robot_arguments(p)
    p.add_argument("--rise", type=finite, default=rise, help=f"step rise h [m] (default {rise})")
    p.add_argument("--tread", type=finite, default=0.4, help="tread width w [m] (default 0.4)")
    for name, text in (("duration", "step duration T [s]"), ("degree", "polynomial degree n")):
        kind = positive_int if name == "degree" else finite
        p.add_argument(
            f"--{name}",
            type=kind,
            # --duration: None when not given, so that --speed-target can refuse both
            default=None if name == "duration" else _default(ClimbProblem, name),
            help=f"{text} (default {_default(ClimbProblem, name)})",
        )
    _limit_arguments(p)
    _posture_arguments(p)
    for name, text in (
        ("dense_factor", "metrics grid = this many times finer than the samples"),
        ("samples", "constraint samples"),
    ):
        p.add_argument(
            f"--{name.replace('_', '-')}",
            type=positive_int,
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
    per.add_argument("--periodic", action="store_const", const=True, default=None,
                     help="the step repeats through the impact: dq(0) = impact(q(T), dq(T)).dq "
                     "(default for --exact)")  # fmt: skip
    per.add_argument("--no-periodic", action="store_const", const=False, dest="periodic")
    p.add_argument(
        "--push-margin",
        type=finite,
        default=0.0,
        metavar="DQ1",
        help="with --exact: the stance contact (friction cone, --normal-force) must also hold "
        "along the zero dynamics after a push of +DQ1 and -DQ1 [rad/s] on the stance tibia's "
        "rate at lift-off, as `simulate --perturb` gives (default 0: none)",
    )
    _free_arguments(p)
    p.add_argument("--cost", choices=COSTS, default=_default(ClimbProblem, "cost"),
                   help="minimize: torque (the paper's J, default), work, electrical (needs "
                   "[motors] in the robot spec) or cot (work / (m g d))")  # fmt: skip
    _solve_arguments(p)
    _start_arguments(p)
    _output_arguments(p)


def _free_arguments(p: argparse.ArgumentParser) -> None:
    """The decision variables beyond the path: the posture, the duration; the torso range."""
    p.add_argument(
        "--free-posture",
        action="store_true",
        help="optimize the boundary posture too (q(0), and q(T) = relabel(q(0)) for a periodic "
        "step, else its own), and where the feet stand on their treads; the posture options "
        "(--hip-back, --torso-lean, --knee-bend) then give the first start",
    )
    p.add_argument(
        "--free-duration",
        type=value_range,
        default=None,
        metavar="LO:HI",
        help="optimize the step duration T within [LO, HI] s (--duration is the start)",
    )
    p.add_argument(
        "--torso-range",
        type=value_range,
        default=None,
        metavar="LO:HI",
        help="keep the torso's angle from vertical within [LO, HI] rad along the whole step "
        "(default: no torso limit, as in the paper)",
    )
    p.add_argument(
        "--foot-margin",
        type=finite,
        default=_default(ClimbProblem, "foot_margin"),
        metavar="M",
        help="with --free-posture: each foot at least M m from its tread's nosing and riser "
        f"(default {_default(ClimbProblem, 'foot_margin')}; tread/2 keeps the feet mid-tread)",
    )
    p.add_argument(
        "--speed-target",
        type=positive,
        default=None,
        metavar="V",
        help="with --periodic: the average speed along the stairs [m/s] instead of --duration "
        "(T = one stair's diagonal / V)",
    )


def _start_arguments(p: argparse.ArgumentParser) -> None:
    """The multi-start's options: --starts, --no-sqp-first, --workers, --seed."""
    p.add_argument(
        "--starts",
        type=positive_int,
        default=None,
        metavar="N",
        help="multi-start: the best of N local solves (deterministic bent straight lines, then "
        "seeded random starts), run in parallel (default 2; 1: the first bent line alone); "
        "the least-squares initial guess is one more if none converges",
    )
    p.add_argument(
        "--no-sqp-first",
        action="store_false",
        dest="sqp_first",
        help="with --starts 1: the solver's own rounds from the start (trust-constr's interior "
        "point from the least-squares guess, slower) instead of an SLSQP solve that "
        "trust-constr then certifies",
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="processes for the starts (default: cores)",
    )
    p.add_argument(
        "--seed", type=nonnegative_int, default=0, help="seed of the random starts (default 0)"
    )


def _posture_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--torso-lean",
        type=finite,
        default=None,
        help="boundary posture: torso lean from vertical [rad] (default 0.1745)",
    )
    p.add_argument(
        "--hip-back",
        type=finite,
        default=None,
        help="boundary posture: hip behind the stance foot at lift-off, fraction of the tread "
        "(default 0.61 climbing, 0.5 otherwise)",
    )
    p.add_argument(
        "--knee-bend",
        type=finite,
        default=None,
        help="boundary posture: knee bend of the more stretched leg [rad], >= 0 (default 0; the "
        "direction of the bend is the robot's)",
    )


def _output_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--output",
        "-o",
        default="out",
        metavar="DIR",
        help="directory of this run's solution.json and PNGs (default out). A directory holds "
        "one run: a new run replaces the files of the one before it, unless it fails where "
        "that one succeeded: then it is written as DIR/solution.failed.json and the earlier "
        "success is kept",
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
        default="sqp",
        help="the optimizer that certifies the multi-start's best and runs the rounds: sqp (this "
        "package's trust-region SQP, default), trust-constr (scipy's trust-region interior "
        "point) or SLSQP",
    )
    p.add_argument(
        "--maxiter",
        type=positive_int,
        default=3000,
        help="iteration limit per round (default 3000)",
    )


def _sweep_parser(sub) -> None:
    from ..sweep import DEFAULTS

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
    sweep.add_argument(
        "--periodic", action="store_true", help="every point's step repeats through the impact"
    )
    sweep.add_argument(
        "--free-posture",
        action="store_true",
        help="optimize every point's boundary posture and foot placement (see climb --help)",
    )
    sweep.add_argument(
        "--degree",
        type=positive_int,
        default=_default(ClimbProblem, "degree"),
        help=f"polynomial degree (default {_default(ClimbProblem, 'degree')})",
    )
    _solve_arguments(sweep)
    for name, text in (("samples", "constraint samples"), ("dense_factor", "metrics grid")):
        sweep.add_argument(
            f"--{name.replace('_', '-')}",
            type=positive_int,
            default=_default(ClimbProblem, name),
            help=f"{text} (default {_default(ClimbProblem, name)})",
        )
    sweep.add_argument(
        "--timeout", type=finite, default=300.0, help="wall-time limit per point [s] (default 300)"
    )
    sweep.add_argument(
        "--workers", type=positive_int, default=None, help="local processes (default: all cores)"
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
    sweep.add_argument(
        "--output",
        "-o",
        default="atlas",
        metavar="DIR",
        help="directory (default atlas); rerun the same grid into it to resume, a different "
        "grid is refused",
    )
    sweep.add_argument("--quiet", "-q", action="store_true", help="no progress bar")


def get_argument_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="rabbit-pin",
        description="Optimal stair-climbing gaits for planar under-actuated bipeds (RABBIT).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    info = sub.add_parser("info", help="load a biped URDF and print its model summary")
    _robot_arguments(info, urdf=True)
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
    report.add_argument("--urdf", default=None, help="URDF of the robot solved for (as --robot)")
    _robot_arguments(report)  # the robot of a custom-robot run or sweep (default: by name)
    _simulate_parser(sub)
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
    view.add_argument(
        "--steps",
        type=at_most(MAX_STEPS, "each step adds about 40 kB to an HTML replay", integer=True),
        default=None,
        metavar="K",
        help=f"stairs: the solved step chained K times (default {DEFAULT_STEPS}), or with "
        f"--simulation its first K simulated steps (default all); at most {MAX_STEPS}",
    )
    view.add_argument(
        "--port", type=port, default=None, help="port of the live page (default: any)"
    )
    view.add_argument(
        "--simulation",
        action="store_true",
        help="replay DIR/simulation.json (written by simulate) instead of the solution",
    )
    _robot_arguments(view)
    return parser


def _simulate_parser(sub) -> None:
    sim = sub.add_parser(
        "simulate",
        help="closed-loop hybrid simulation of a solved gait up a flight of stairs",
        description="Track DIR/solution.json with input-output linearization (torques "
        "saturated), impacts at touch-down, and print the Poincare return map's eigenvalues.",
    )
    sim.add_argument("dir", metavar="DIR", help="folder with solution.json")
    sim.add_argument(
        "--stairs",
        type=at_most(MAX_STAIRS, "each stair takes seconds", integer=True),
        default=10,
        help=f"steps to climb, at most {MAX_STAIRS} (default 10)",
    )
    sim.add_argument(
        "--perturb",
        type=within(MAX_PUSH, "ten times the paper's speed limit"),
        default=0.0,
        metavar="DQ1",
        help="push: add DQ1 [rad/s] to the stance tibia's initial angular velocity (default 0)",
    )
    sim.add_argument(
        "--omega",
        type=at_most(MAX_OMEGA, "the closed loop gets as stiff as omega to integrate"),
        default=20.0,
        help=f"output-dynamics bandwidth [rad/s], at most {MAX_OMEGA:g} (default 20)",
    )
    sim.add_argument(
        "--torque-limit",
        type=positive,
        default=None,
        metavar="N_M",
        help="the controller's torque saturation [N m], in either engine, separate from the "
        "plan's limit (default: the solution's torque limit; e.g. a gait planned with --torque "
        "120 tracked with --torque-limit 150 leaves the controller 30 N m of headroom)",
    )
    sim.add_argument(
        "--mu",
        type=positive,
        default=None,
        help="the friction the ground offers, in either engine (default: the solution's limit; "
        "a gait planned with --mu 0.5 can be tested on the paper's 0.69)",
    )
    sim.add_argument("--no-poincare", action="store_true", help="skip the return-map analysis")
    sim.add_argument("--quiet", "-q", action="store_true", help="no progress bar")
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
