"""Boundary postures for any stairs: consistent lift-off and touch-down configurations from a
few posture rules (hip behind the stance foot, torso lean, knee bend).

:func:`boundary_configurations` places the feet in the middle of their treads and the hip where
the rules say; with the defaults a 20 x 40 cm climb gives the paper's Table 2. They are the
fixed postures of a step, or the starts of a free posture's multi-start
(:mod:`rabbit_pin.formulations.free_time`).
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InvalidArgumentError
from .model import Biped, check_stance, other_leg
from .stairs import Stairs


def _finite(name: str, value: float) -> None:
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)):
        raise InvalidArgumentError(f"{name}={value!r} is not a finite number")


#: Table 2's hip, 0.2439 m behind the stance foot at lift-off, as a fraction of the 0.4 m tread.
TABLE2_HIP_BACK = 0.6097


def default_hip_back(rise: float) -> float:
    """Hip behind the stance foot at lift-off, as a fraction of the tread: Table 2's 0.61 for
    a climb, 0.5 (midway between the feet) on level ground and going down."""
    return TABLE2_HIP_BACK if rise > 0.0 else 0.5


def _leg_angles(
    foot: np.ndarray, hip: np.ndarray, tibia: float, femur: float, bend: float = 1.0
) -> tuple:
    """Tibia (foot -> knee) and femur (knee -> hip) angles of a leg, knee bent forward
    (``bend=1``, q2, q5 >= 0) or backward (``bend=-1``)."""
    d = float(np.linalg.norm(hip - foot))
    beta = math.atan2(*(hip - foot))
    gamma = math.acos(np.clip((tibia**2 + d**2 - femur**2) / (2.0 * tibia * d), -1.0, 1.0))
    phi_t = beta + bend * gamma
    knee = foot + tibia * np.array([math.sin(phi_t), math.cos(phi_t)])
    return phi_t, math.atan2(*(hip - knee))


def boundary_configurations(
    robot: Biped,
    stairs: Stairs,
    torso_lean: float = 0.1745,
    hip_back: float | None = None,
    knee_bend: float = 0.0,
    stance: str = "left",
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A consistent initial/final pair for given stairs.

    At lift-off the stance (leading) foot is in the middle of its tread at the origin and the
    trailing foot in the middle of the tread behind, (-w, -h). The hip is ``hip_back * w``
    behind the stance foot, as high as the more stretched leg allows with its knee bent by
    ``knee_bend`` (0: straight; a negative bend is refused, it would give the posture of the
    positive one); the other leg reaches it with its knee bent forward (backward
    if ``robot.knee_direction`` is -1, from the robot spec's ``knee = "backward"``). The torso
    leans forward by ``torso_lean`` (absolute, from vertical). The final configuration is the
    initial one relabeled, so the step repeats on alternating legs. With the defaults
    (``hip_back`` from :func:`default_hip_back`) a 20 x 40 cm climb gives the paper's Table 2 to
    1e-4 rad: its trailing leg is the straight one.

    Raises
    ------
    InvalidArgumentError
        If the legs cannot reach the treads.
    """
    check_stance(stance)
    hip_back = default_hip_back(stairs.rise) if hip_back is None else hip_back
    for name, v in (("torso_lean", torso_lean), ("hip_back", hip_back), ("knee_bend", knee_bend)):
        _finite(name, v)
    if not 0.0 <= knee_bend < math.pi:
        # the reach depends on cos(knee_bend): -b would silently give the posture of +b
        raise InvalidArgumentError(
            f"knee_bend={knee_bend} rad; expected 0 <= knee_bend < pi (how far the more "
            "stretched leg's knee is bent; the direction of the bend comes from the robot, "
            "knee = 'backward' in its spec)"
        )
    st, sw = robot.legs[stance], robot.legs[other_leg(stance)]
    feet = {"stance": (np.zeros(2), st), "trailing": (stairs.start_foot, sw)}
    x_hip = -hip_back * stairs.tread
    heights = {}
    for name, (foot, leg) in feet.items():
        lt, lf = leg.tibia_length, leg.femur_length
        reach = math.sqrt(lt**2 + lf**2 + 2.0 * lt * lf * math.cos(knee_bend))
        dx = x_hip - foot[0]
        if abs(dx) >= reach:
            raise InvalidArgumentError(
                f"stairs with tread {stairs.tread} m and rise {stairs.rise} m are out of reach: "
                f"the hip, {abs(dx):.3f} m from the {name} foot horizontally, is beyond that "
                f"leg's {reach:.3f} m (hip_back {hip_back}, knee_bend {knee_bend} rad)"
            )
        heights[name] = foot[1] + math.sqrt(reach**2 - dx**2)
    hip = np.array([x_hip, min(heights.values())])
    for name, (foot, leg) in feet.items():
        length = leg.tibia_length + leg.femur_length
        if hip[1] - foot[1] < 0.5 * length:
            raise InvalidArgumentError(
                f"stairs with tread {stairs.tread} m and rise {stairs.rise} m are out of reach: "
                f"the hip would be {hip[1] - foot[1]:.3f} m above the {name} foot; expected at "
                f"least half the leg length ({0.5 * length:.3f} m)"
            )
    knee = float(getattr(robot, "knee_direction", 1.0))  # -1: knees bend backward (Bolt)
    phi1, phi2 = _leg_angles(feet["stance"][0], hip, st.tibia_length, st.femur_length, knee)
    phi5, phi4 = _leg_angles(feet["trailing"][0], hip, sw.tibia_length, sw.femur_length, knee)
    phi3 = torso_lean
    q = np.array([phi1, phi1 - phi2, phi2 - phi3, phi3 - phi4, phi5 - phi4])
    # The URDF may put the paper angles at an offset from its joints: go through the robot's map.
    q_end = robot.relabel(q, other_leg(stance))
    return tuple(float(v) for v in q), tuple(float(v) for v in q_end)
