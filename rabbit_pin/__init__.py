"""rabbit_pin: optimal stair-climbing gaits for planar under-actuated bipeds, on Pinocchio."""

from .dynamics import ForwardDynamics, Impact, InverseDynamics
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
from .robot import Biped, Leg, PointKinematics, load_biped, load_rabbit, rabbit_urdf_path

__version__ = "0.1.0"

__all__ = [
    "Biped",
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
    "load_rabbit",
    "rabbit_urdf_path",
]
