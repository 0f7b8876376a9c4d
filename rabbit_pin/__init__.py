"""rabbit_pin: optimal stair-climbing gaits for planar under-actuated bipeds, on Pinocchio."""

from .errors import (
    InvalidArgumentError,
    InvalidInertiaError,
    InvalidMassError,
    JointAxisError,
    JointLimitError,
    LegStructureError,
    RabbitPinError,
    SolutionFileError,
    UnsupportedJointError,
    URDFError,
    URDFNotFoundError,
    URDFSyntaxError,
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
from .problem import ClimbProblem, Limits, limits_for, stair_problem
from .simulate import Simulator
from .solution import Solution
from .solve import solve
from .stairs import Stairs

__version__ = "0.1.0"

__all__ = [
    "Biped",
    "ClimbProblem",
    "Limits",
    "Simulator",
    "Solution",
    "Stairs",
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
    "PointKinematics",
    "RabbitPinError",
    "SolutionFileError",
    "URDFError",
    "URDFNotFoundError",
    "URDFSyntaxError",
    "UnsupportedJointError",
    "load_biped",
    "limits_for",
    "load_rabbit",
    "rabbit_urdf_path",
    "solve",
    "stair_problem",
]
