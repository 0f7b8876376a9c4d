"""Necessary conditions of a climb problem: what no motion can satisfy is refused before any
solve (:func:`check_feasible`, run by :func:`rabbit_pin.solver.solve` and by a sweep for each
of its points), each with a one-line reason naming the value and the bound."""

from __future__ import annotations

import math

import numpy as np

from .errors import InvalidArgumentError
from .limits import joint_ranges
from .model import Biped, other_leg
from .problem import ClimbProblem
from .stairs import Stairs

#: How far [rad] a boundary posture may be outside a joint range (a solution's joint-range
#: violation is judged against 1e-6 rad, FEASIBILITY_TOL over the range's 1 rad scale).
RANGE_TOL = 1e-6


def check_feasible(problem: ClimbProblem, robot: Biped) -> None:
    """Refuse a problem that no motion can satisfy, by necessary conditions cheap to check.

    Each is a bound that every motion from ``q_start`` to ``q_end`` in ``duration`` must
    respect, whatever the optimizer finds:

    * both boundary postures inside every joint range (the URDF's, and ``limits.knee`` on the
      knee flexions q2, q5): the step starts and ends there;
    * ``|q_end_i - q_start_i| / T <= limits.speed`` for each paper coordinate: some instant
      moves that fast (the mean value theorem);
    * ``limits.clearance`` within the reach of the swing tibia: its knee is never farther from
      the stance foot than the stance leg, the hips' offset and the swing femur together, which
      bounds its distance to the stairs (the exact distance, sampled on a disc, plus the
      sampling's spacing: the distance is 1-Lipschitz);
    * ``limits.normal_force`` at most the mean normal force the step can have,
      m (g + (v_z(T) - v_z(0)) / T), with the COM's vertical speed at lift-off and touch-down
      bounded through its Jacobian by the speed limit.

    With free ends (``problem.free``: the postures or T are decision variables, their values
    here only the start) only the clearance's reach is checked: the others bound a motion
    between the given postures in the given T.

    Called by :func:`~rabbit_pin.solver.solve` before any work, and by a sweep for each point
    (:func:`rabbit_pin.sweep.check_points`).

    Raises
    ------
    InvalidArgumentError
        The first condition that fails, naming the value and the bound.
    """
    lim, T = problem.limits, problem.duration
    if problem.free:  # the postures and T are the optimizer's: only what holds for any
        return _check_reach(problem, robot)
    for name, q in (("q_start (lift-off)", problem.q_start), ("q_end (touch-down)", problem.q_end)):
        for row, off, lo, hi, joint in joint_ranges(robot, problem):
            value = float(np.dot(row, q) + off)
            if not lo - RANGE_TOL <= value <= hi + RANGE_TOL:
                where = "limits.knee" if joint in ("q2", "q5") else "its URDF range"
                raise InvalidArgumentError(
                    f"the boundary posture {name} puts {joint} at {value:.4f} rad, outside "
                    f"{where} [{lo:g}, {hi:g}] rad: no step can start or end there; expected "
                    "a posture inside the joint ranges (torso_lean, hip_back and knee_bend "
                    "set it)"
                )
    move = np.abs(np.subtract(problem.q_end, problem.q_start))
    k = int(np.argmax(move))
    if move[k] / T > lim.speed * (1.0 + 1e-9):
        raise InvalidArgumentError(
            f"q{k + 1} moves {move[k]:.4f} rad from q_start to q_end in T = {T:g} s, a mean "
            f"speed of {move[k] / T:.4g} rad/s above limits.speed = {lim.speed:g} rad/s; "
            f"expected a duration >= {move[k] / lim.speed:.4g} s or a higher speed limit"
        )
    _check_reach(problem, robot)
    most, speeds = _mean_normal_force_bound(problem, robot)
    if lim.normal_force > most:
        raise InvalidArgumentError(
            f"limits.normal_force={lim.normal_force:g} N cannot hold for T = {T:g} s: the stance "
            f"foot's normal force averages m (g + (v_z(T) - v_z(0)) / T), at most {most:.4g} N "
            f"for {robot.total_mass:.4g} kg whose COM rises or falls at most "
            f"{speeds[0]:.3g} m/s at lift-off and {speeds[1]:.3g} m/s at touch-down "
            f"(|dq_i| <= {lim.speed:g} rad/s); expected a minimum F_z below {most:.4g} N"
        )


def _tibia_reach(problem: ClimbProblem, robot: Biped) -> tuple[float, float]:
    """How far the swing knee can be from the stance foot [m], and an upper bound of the
    swing tibia's distance to the stairs [m] (the knee's, largest over that disc)."""
    st, sw = robot.legs[problem.stance], robot.legs[other_leg(problem.stance)]
    pts = robot.points(np.array(problem.q_start), problem.stance)
    hips = float(np.linalg.norm(pts["swing_hip"] - pts["stance_hip"]))
    reach = st.tibia_length + st.femur_length + hips + sw.femur_length
    return reach, _largest_distance(problem.stairs, reach, 1e-3 * reach)


def _largest_distance(stairs: Stairs, radius: float, tol: float) -> float:
    """An upper bound, within ``tol`` [m], of the distance to the stairs over the disc of
    ``radius`` [m] about the origin: square cells, each bounded by the distance at its
    centre plus its half-diagonal (the distance is 1-Lipschitz), split while they may hold
    more than the best centre inside the disc."""
    half = radius / 8.0
    axis = np.arange(-radius + half, radius, 2.0 * half)
    centres = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    while True:
        diag = half * math.sqrt(2.0)
        centres = centres[np.hypot(centres[:, 0], centres[:, 1]) <= radius + diag]
        d = stairs.distance(centres)
        inside = np.hypot(centres[:, 0], centres[:, 1]) <= radius
        best = d[inside].max(initial=-np.inf)
        upper = d + diag
        if diag <= tol:
            return float(upper.max())
        centres = centres[upper > best]
        half /= 2.0
        offsets = half * np.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]])
        centres = (centres[:, None, :] + offsets[None]).reshape(-1, 2)


def _mean_normal_force_bound(problem: ClimbProblem, robot: Biped) -> tuple[float, tuple]:
    """The largest mean F_z [N] a step can have, and the COM's largest vertical speeds [m/s]
    at q_start and q_end (sum over i of |d z_com / d q_i| times limits.speed)."""
    import pinocchio as pin

    speeds = []
    for q in (problem.q_start, problem.q_end):
        v = robot.velocity(np.tile(q, (5, 1)), np.eye(5), problem.stance)  # (5, nv) columns
        J = pin.jacobianCenterOfMass(robot.model, robot.model.createData(),
                                     robot.configuration(np.array(q), problem.stance))  # fmt: skip
        speeds.append(float(np.abs(J[2] @ v.T).sum()) * problem.limits.speed)
    m, g = robot.total_mass, 9.81
    return m * (g + (speeds[0] + speeds[1]) / problem.duration), tuple(speeds)


def _check_reach(problem: ClimbProblem, robot: Biped) -> None:
    """``limits.clearance`` within the swing tibia's reach (:func:`check_feasible`)."""
    reach, farthest = _tibia_reach(problem, robot)
    if problem.limits.clearance > farthest:
        st = problem.stairs
        raise InvalidArgumentError(
            f"limits.clearance={problem.limits.clearance:g} m is beyond the legs' reach: the "
            f"swing knee is never more than {reach:.3f} m from the stance foot, so the swing "
            f"tibia is never more than {farthest:.3f} m from these stairs (tread {st.tread:g} m, "
            f"rise {st.rise:g} m); expected a clearance below {farthest:.3f} m"
        )
