"""The robot: URDF reading and checks, specs, the planar Pinocchio model, kinematics, dynamics
and the impact map. Nothing here depends on the rest of the package."""

from .biped import Biped, PointKinematics
from .build import Leg
from .coordinates import STANCES, check_stance, other_leg
from .dynamics import ForwardDynamics, InverseDynamics
from .impact import Impact, ImpactMap
from .load import load_biped, load_rabbit
from .spec import rabbit_urdf_path

__all__ = [
    "STANCES",
    "Biped",
    "ForwardDynamics",
    "Impact",
    "ImpactMap",
    "InverseDynamics",
    "Leg",
    "PointKinematics",
    "check_stance",
    "load_biped",
    "load_rabbit",
    "other_leg",
    "rabbit_urdf_path",
]
