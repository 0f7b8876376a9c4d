"""Boundary postures for any stairs: consistent lift-off and touch-down configurations from a
few posture rules (hip behind the stance foot, torso lean, knee bend), and
:func:`stair_problem`, a problem for any stairs with them.

:func:`boundary_configurations` places the feet in the middle of their treads and the hip where
the rules say; with the defaults a 20 x 40 cm climb gives the paper's Table 2. They are the
fixed postures of a step, or the starts of a free posture's multi-start
(:mod:`rabbit_pin.formulations.free_time`).
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np

from .arguments import finite, flag
from .errors import InvalidArgumentError
from .model import Biped, check_stance, other_leg
from .problem import TABLE2_END, TABLE2_START, ClimbProblem, check_robot
from .stairs import Stairs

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
        finite(name, v)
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
                f"stairs with tread {stairs.tread:g} m and rise {stairs.rise:g} m are out of "
                f"reach: the hip, {abs(dx):.4g} m from the {name} foot horizontally, is beyond "
                f"that leg's {reach:.3f} m (hip_back {hip_back:g}, knee_bend {knee_bend:g} rad)"
            )
        heights[name] = foot[1] + math.sqrt(reach**2 - dx**2)
    hip = np.array([x_hip, min(heights.values())])
    for name, (foot, leg) in feet.items():
        length = leg.tibia_length + leg.femur_length
        if hip[1] - foot[1] < 0.5 * length:
            raise InvalidArgumentError(
                f"stairs with tread {stairs.tread:g} m and rise {stairs.rise:g} m are out of "
                f"reach: the hip would be {hip[1] - foot[1]:.4g} m above the {name} foot; "
                f"expected at least half the leg length ({0.5 * length:.3f} m)"
            )
    knee = float(getattr(robot, "knee_direction", 1.0))  # -1: knees bend backward (Bolt)
    phi1, phi2 = _leg_angles(feet["stance"][0], hip, st.tibia_length, st.femur_length, knee)
    phi5, phi4 = _leg_angles(feet["trailing"][0], hip, sw.tibia_length, sw.femur_length, knee)
    phi3 = torso_lean
    q = np.array([phi1, phi1 - phi2, phi2 - phi3, phi3 - phi4, phi5 - phi4])
    # The URDF may put the paper angles at an offset from its joints: go through the robot's map.
    q_end = robot.relabel(q, other_leg(stance))
    return tuple(float(v) for v in q), tuple(float(v) for v in q_end)


def _speed_duration(stairs: Stairs, speed: float, periodic: bool, kwargs: dict) -> float:
    """T of a periodic step at an average speed along the stairs [s]."""
    finite("speed_target", speed)
    if speed <= 0.0:
        raise InvalidArgumentError(f"speed_target={speed} m/s; expected a speed > 0")
    if not periodic:
        raise InvalidArgumentError(
            "speed_target needs a periodic step (its progress per step is one stair); a step "
            "that does not repeat advances by what its postures make it, so give its duration"
        )
    for name in ("free_duration", "duration"):
        if kwargs.get(name) is not None:
            raise InvalidArgumentError(
                f"speed_target fixes T (one stair per step); it cannot go with {name}"
            )
    return math.hypot(stairs.tread, stairs.rise) / speed


#: The stairs of the paper's Table 2 (tread, rise) [m].
TABLE2_STAIRS = (0.4, 0.2)


def stair_problem(
    robot: Biped,
    rise: float = 0.2,
    tread: float = 0.4,
    torso_lean: float | None = None,
    hip_back: float | None = None,
    knee_bend: float | None = None,
    periodic: bool | None = None,
    speed_target: float | None = None,
    **kwargs,
) -> ClimbProblem:
    """A problem for any stairs (descent: rise < 0) with consistent boundary configurations.

    The boundary configurations come from :func:`boundary_configurations` (posture defaults:
    torso lean 0.1745 rad, :func:`default_hip_back`, straight knee); for RABBIT on the paper's
    20 x 40 cm stairs with no posture given they are the paper's Table 2 values, which the
    computed ones match to 1e-4 rad, so every entry point solves the paper's climb for those
    stairs. ``periodic`` defaults to True for the exact zero dynamics (virtual constraints are
    designed for a repeating gait) and False otherwise. ``speed_target`` [m/s] (a periodic
    step): the average speed along the stairs instead of a duration, T = hypot(tread, rise) /
    speed_target (a periodic step on uniform stairs advances one stair, whatever its posture,
    so the speed fixes T). Other keyword arguments are :class:`ClimbProblem` fields.

    Raises
    ------
    InvalidArgumentError
        If the legs cannot reach the treads, or a boundary posture puts a body segment inside
        the stairs (:meth:`ClimbProblem.check_boundary`); solve refuses what no motion can
        satisfy (:mod:`rabbit_pin.feasibility`).
    TypeError
        ``robot`` is not a :class:`Biped`, or a keyword is not a :class:`ClimbProblem` field.
    """
    check_robot(robot)
    fixed = ("stairs", "q_start", "q_end", "periodic")
    allowed = [f.name for f in fields(ClimbProblem) if f.name not in fixed]
    unknown = sorted(set(kwargs) - set(allowed))
    if unknown:
        raise TypeError(
            f"stair_problem() got unexpected keyword arguments {unknown}; expected rise, tread, "
            f"torso_lean, hip_back, knee_bend, periodic, speed_target or ClimbProblem fields "
            f"{allowed}"
        )
    if periodic is not None:
        flag("periodic", periodic)
    posture = {"torso_lean": torso_lean, "hip_back": hip_back, "knee_bend": knee_bend}
    for name in (k for k, v in posture.items() if v is not None):
        finite(name, posture[name])
    stairs = Stairs(tread=tread, rise=rise)
    stance = kwargs.get("stance", "left")
    if periodic is None:
        periodic = kwargs.get("zero_dynamics") == "exact"
    if speed_target is not None:
        kwargs["duration"] = _speed_duration(stairs, speed_target, periodic, kwargs)
    paper = (tread, rise) == TABLE2_STAIRS and robot.name == "rabbit" and stance == "left"
    if paper and all(v is None for v in posture.values()):
        q0, q1 = TABLE2_START, TABLE2_END
    else:
        q0, q1 = boundary_configurations(
            robot,
            stairs,
            0.1745 if torso_lean is None else torso_lean,
            hip_back,
            0.0 if knee_bend is None else knee_bend,
            stance,
        )
    problem = ClimbProblem(stairs=stairs, q_start=q0, q_end=q1, periodic=periodic, **kwargs)
    problem.check_boundary(robot)  # stairs the robot cannot stand on are refused here
    return problem
