"""Periodic steps through the impact: dq(0) = impact(q(T), dq(T)).dq, with a valid impact.

The paper fixes the boundary configurations but not the velocities. With q(T) = q_end fixed
(exactly, by the parametrization), the impact map is *linear* in the pre-impact velocity: the
strike solves  M(x) (v+ - v-) = J^T F,  J v+ = 0  at a fixed configuration x, so

    dq+ = L dq(T),   impulse F = K dq(T),   old stance foot velocity after the strike = V dq(T),

with constant matrices L (5x5), K (2x5), V (2x5) built column by column from
:func:`rabbit_pin.dynamics.impact`. dq(0) and dq(T) are affine in the decision vector, so the
periodicity condition is a linear equality and the impact conditions are linear inequalities:

* the impulse points into the tread: F_z >= ``MIN_IMPULSE``;
* it lies inside the friction cone: |F_x| <= mu F_z;
* the old stance foot leaves the ground: its upward velocity right after the strike is
  >= ``MIN_LIFTOFF_SPEED``.

They are exact, not linearized. A periodic step also needs q(0) = relabel(q(T)), which the
boundary configurations must already satisfy (checked). For a robot whose legs differ, the
repeated motion alternates legs, so one step's periodicity is then only an approximation.
"""

from __future__ import annotations

import numpy as np

from .errors import InvalidArgumentError
from .model.impact import ImpactMap
from .trajectory import basis

#: Smallest normal impulse of the strike [N s]: the foot pushes into the tread.
MIN_IMPULSE = 1e-3
#: Smallest upward speed of the old stance foot right after the strike [m/s].
MIN_LIFTOFF_SPEED = 0.01
#: Tolerance on q(0) = relabel(q(T)) for a periodic problem [rad].
RELABEL_TOL = 1e-3


def check_periodic_ends(robot, problem) -> None:
    """q_start must be the relabeled q_end for the step to repeat."""
    q_plus = robot.relabel(np.array(problem.q_end), problem.stance)
    err = float(np.abs(q_plus - np.array(problem.q_start)).max())
    if err > RELABEL_TOL:
        raise InvalidArgumentError(
            f"periodic: q_start={problem.q_start} is not the relabeled q_end "
            f"({np.round(q_plus, 5).tolist()}; max difference {err:.2e} rad > {RELABEL_TOL}); "
            "a step that repeats needs q(0) = relabel(q(T))"
        )


def _velocity_map(tr, t: float) -> tuple[np.ndarray, np.ndarray]:
    """dq(t) = D z + d (D: (5, nz))."""
    p = tr.problem
    b = basis(p.degree, p.duration, np.array([t]))
    nf = p.degree - 1
    D = np.zeros((5, tr.size))
    for k in range(5):
        D[k, k * nf : (k + 1) * nf] = b.b1[0, 1:-1]
    d = tr.trajectory(np.zeros(tr.size), b)[1][0]
    return D, d


def periodic_rows(tr) -> dict:
    """The linear rows of a periodic step.

    Returns
    -------
    dict with ``A_eq, b_eq`` (A_eq z = b_eq: dq(0) = L dq(T), [rad/s]) and ``G, h``
    (G z <= h, normalized: impulse into the tread, friction cone, lift-off), and ``kinds``.
    """
    p = tr.problem
    imp = ImpactMap.at(tr.robot, np.array(p.q_end), p.stance)
    D0, d0 = _velocity_map(tr, 0.0)
    DT, dT = _velocity_map(tr, p.duration)
    A_eq = D0 - imp.L @ DT
    b_eq = imp.L @ dT - d0
    # impulse F = K (DT z + dT); scaled by the robot's momentum at 1 m/s
    s = tr.robot.total_mass * 1.0
    Fx, Fz = imp.K @ DT / s, imp.K @ dT / s
    mu = p.limits.mu
    G = np.vstack(
        (
            -Fx[1],  # F_z >= MIN_IMPULSE
            Fx[0] - mu * Fx[1],  # F_x <= mu F_z
            -Fx[0] - mu * Fx[1],  # -F_x <= mu F_z
            -(imp.V @ DT)[1],  # v_z(old stance foot) >= MIN_LIFTOFF_SPEED
        )
    )
    h = np.array(
        (
            Fz[1] - MIN_IMPULSE / s,
            -(Fz[0] - mu * Fz[1]),
            -(-Fz[0] - mu * Fz[1]),
            (imp.V @ dT)[1] - MIN_LIFTOFF_SPEED,
        )
    )
    return {
        "A_eq": A_eq,
        "b_eq": b_eq,
        "G": G,
        "h": h,
        "kinds": ["impact_normal", "impact_friction", "impact_friction", "liftoff"],
    }


def project(z: np.ndarray, A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The nearest z' (Euclidean) with A z' = b."""
    return z - np.linalg.lstsq(A, A @ z - b, rcond=None)[0]


def impact_metrics(robot, problem, q, dq) -> dict:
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
