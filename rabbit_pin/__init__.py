"""rabbit_pin: optimal stair-climbing gaits for planar under-actuated bipeds, on Pinocchio.

The public API, in the order data flows:

* the robot: :func:`load_rabbit`, :func:`load_biped`, :class:`Biped`;
* the problem: :class:`Stairs`, :class:`Limits`, :func:`limits_for`, :class:`ClimbProblem`,
  :func:`stair_problem`;
* solving: :func:`solve` -> :class:`Solution` (``Solution.load`` reads a saved one), and
  :class:`Planner` for re-solves over a family of problems;
* using a gait: :class:`Simulator`, :class:`Viewer`, :func:`write_replay_html`,
  :func:`write_report`, and sweeps (:class:`SweepSpec`, :func:`run_sweep`);
* the errors: :class:`RabbitPinError` and its subclasses.

The viewer, the report and the sweep load meshcat, plotly and their executors on first use.
"""

from .errors import (
    InvalidArgumentError,
    InvalidInertiaError,
    InvalidMassError,
    JointAxisError,
    JointLimitError,
    LegStructureError,
    RabbitPinError,
    RabbitPinWarning,
    ReportError,
    RobotMismatchError,
    RobotSpecError,
    SolutionFileError,
    SweepError,
    UnsupportedJointError,
    URDFError,
    URDFNotFoundError,
    URDFSyntaxError,
    ViewerError,
)
from .model import (
    Biped,
    ForwardDynamics,
    Impact,
    InverseDynamics,
    Leg,
    PointKinematics,
    load_biped,
    load_rabbit,
    rabbit_urdf_path,
)
from .postures import stair_problem
from .problem import ClimbProblem, Limits, limits_for
from .simulate import Simulator
from .solution import Solution
from .solver import Planner, solve
from .stairs import Stairs

__version__ = "0.1.0"

#: name -> module of the names loaded on first use (their modules import heavier libraries)
_LAZY = {
    "Viewer": "viewer",
    "write_replay_html": "viewer",
    "write_report": "report",
    "SweepSpec": "sweep",
    "run_sweep": "sweep",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'rabbit_pin' has no attribute {name!r}")


__all__ = [
    "Biped",
    "ClimbProblem",
    "ForwardDynamics",
    "Impact",
    "InvalidArgumentError",
    "InvalidInertiaError",
    "InvalidMassError",
    "InverseDynamics",
    "JointAxisError",
    "JointLimitError",
    "Leg",
    "LegStructureError",
    "Limits",
    "Planner",
    "PointKinematics",
    "RabbitPinError",
    "RabbitPinWarning",
    "ReportError",
    "RobotMismatchError",
    "RobotSpecError",
    "Simulator",
    "Solution",
    "SolutionFileError",
    "Stairs",
    "SweepError",
    "SweepSpec",
    "URDFError",
    "URDFNotFoundError",
    "URDFSyntaxError",
    "UnsupportedJointError",
    "Viewer",
    "ViewerError",
    "limits_for",
    "load_biped",
    "load_rabbit",
    "rabbit_urdf_path",
    "run_sweep",
    "solve",
    "stair_problem",
    "write_replay_html",
    "write_report",
]
