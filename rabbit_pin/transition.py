"""Step to step: the periodicity of a step through its impact, and the impact's admissibility.

A step repeats when dq(0) = impact(q(T), dq(T)).dq, and it needs q(0) = relabel(q(T))
(:func:`check_periodic_ends`). With q(T) = q_end fixed the impact map is linear in the
pre-impact velocity (:class:`~rabbit_pin.model.ImpactMap`: dq+ = L dq-, impulse F = K dq-,
old stance foot velocity V dq-), so the rows below are exact functions of dq(0) and dq(T):

* periodicity: dq(0) - L dq(T) = 0  [rad/s];
* the impulse points into the tread: F_z >= ``MIN_IMPULSE``;
* it lies inside the friction cone: |F_x| <= mu F_z;
* the old stance foot leaves the ground: its upward velocity right after the strike is
  >= ``MIN_LIFTOFF_SPEED``.

For the time polynomial dq(0) and dq(T) are affine in the decision vector, so these are linear
rows; the phase formulation evaluates them with its own Jacobians. For a robot whose legs
differ, the repeated motion alternates legs, so one step's periodicity is then only an
approximation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InvalidArgumentError
from .model import Biped, ImpactMap
from .problem import ClimbProblem

#: Smallest normal impulse of the strike [N s]: the foot pushes into the tread.
MIN_IMPULSE = 1e-3
#: Smallest upward speed of the old stance foot right after the strike [m/s].
MIN_LIFTOFF_SPEED = 0.01
#: Tolerance on q(0) = relabel(q(T)) for a periodic problem [rad].
RELABEL_TOL = 1e-3
#: Kinds of the impact rows, in order.
IMPACT_KINDS = ("impact_normal", "impact_friction", "impact_friction", "liftoff")


def check_periodic_ends(robot: Biped, problem: ClimbProblem) -> None:
    """q_start must be the relabeled q_end for the step to repeat."""
    q_plus = robot.relabel(np.array(problem.q_end), problem.stance)
    err = float(np.abs(q_plus - np.array(problem.q_start)).max())
    if err > RELABEL_TOL:
        raise InvalidArgumentError(
            f"periodic: q_start={problem.q_start} is not the relabeled q_end "
            f"({np.round(q_plus, 5).tolist()}; max difference {err:.2e} rad > {RELABEL_TOL}); "
            "a step that repeats needs q(0) = relabel(q(T))"
        )


@dataclass(frozen=True)
class TransitionRows:
    """The periodicity equality and the impact inequalities at one decision vector.

    For a motion affine in x, evaluated at x = 0: ``A x = b`` with A = eq_jacobian,
    b = -eq_values, and ``G x <= h`` with G = jacobian, h = -values.

    Attributes
    ----------
    eq_values : (5,) array [rad/s]; eq_jacobian : (5, nx)
    values : (4,) array, normalized (impulse by the robot's momentum at 1 m/s); jacobian (4, nx)
    """

    eq_values: np.ndarray
    eq_jacobian: np.ndarray
    values: np.ndarray
    jacobian: np.ndarray


def transition_rows(
    imp: ImpactMap,
    problem: ClimbProblem,
    mass: float,
    dq0: np.ndarray,
    dqT: np.ndarray,
    D0: np.ndarray,
    DT: np.ndarray,
) -> TransitionRows:
    """The rows for dq(0) = dq0, dq(T) = dqT with Jacobians D0, DT (5, nx)."""
    s = mass * 1.0
    FJ, F = imp.K @ DT / s, imp.K @ dqT / s
    values, jacobian = _impact_rows(F, FJ, (imp.V @ dqT)[1], (imp.V @ DT)[1], problem.limits.mu, s)
    return TransitionRows(dq0 - imp.L @ dqT, D0 - imp.L @ DT, values, jacobian)


def _impact_rows(F, FJ, vz, vz_jac, mu: float, s: float) -> tuple[np.ndarray, np.ndarray]:
    """The impact's inequalities (normalized impulse F = impulse / s, its Jacobian FJ; the old
    stance foot's upward speed vz after the strike, its Jacobian), values and Jacobian."""
    values = np.array(
        (
            MIN_IMPULSE / s - F[1],
            F[0] - mu * F[1],
            -F[0] - mu * F[1],
            MIN_LIFTOFF_SPEED - vz,
        )
    )
    jacobian = np.vstack(
        (
            -FJ[1],  # F_z >= MIN_IMPULSE
            FJ[0] - mu * FJ[1],  # F_x <= mu F_z
            -FJ[0] - mu * FJ[1],  # -F_x <= mu F_z
            -vz_jac,  # v_z(old stance foot) >= MIN_LIFTOFF_SPEED
        )
    )
    return values, jacobian


def moving_transition_rows(ij, problem: ClimbProblem, mass: float, e, jac: bool) -> TransitionRows:
    """The rows of :func:`transition_rows` for a step whose touch-down posture moves with x:
    ``ij`` the strike's :class:`~rabbit_pin.model.impact.ImpactJacobian` at (q(T), dq(T)), ``e``
    the motion at lift-off and touch-down (two samples, with jq and jdq when ``jac``); the
    values at x itself (not at x = 0 as for a fixed posture)."""
    s = mass * 1.0
    imp = ij.impact
    nx = e.jq.shape[-1] if jac else 0
    if jac:
        jqT, D0, DT = e.jq[1], e.jdq[0], e.jdq[1]
        plus_j = ij.dq_plus_dq @ jqT + ij.L @ DT
        FJ = (ij.impulse_dq @ jqT + ij.K @ DT) / s
        vz_j = (ij.liftoff_dq @ jqT + ij.V @ DT)[1]
    else:
        D0 = plus_j = np.zeros((5, nx))
        FJ, vz_j = np.zeros((2, nx)), np.zeros(nx)
    values, jacobian = _impact_rows(
        imp.impulse / s, FJ, imp.liftoff_velocity[1], vz_j, problem.limits.mu, s
    )
    return TransitionRows(e.dq[0] - imp.dq, D0 - plus_j, values, jacobian)


def impact_metrics(robot: Biped, problem: ClimbProblem, q: np.ndarray, dq: np.ndarray) -> dict:
    """The strike at the end of a sampled step, and how far the step is from repeating.

    ``periodicity_residual`` = max |dq(0) - impact(q(T), dq(T)).dq| [rad/s] (for any step);
    ``impact_impulse`` (F_x, F_z) [N s]; ``impact_friction`` |F_x| / F_z; ``liftoff_speed``
    [m/s] (upward velocity of the old stance foot right after the strike).
    """
    imp = robot.impact(q[-1], dq[-1], problem.stance)
    F = imp.impulse
    return {
        "periodicity_residual": float(np.abs(dq[0] - imp.dq).max()),
        "impact_impulse": [float(F[0]), float(F[1])],
        "impact_friction": float(abs(F[0]) / F[1]) if F[1] > 0 else float("inf"),
        "liftoff_speed": float(imp.liftoff_velocity[1]),
    }
