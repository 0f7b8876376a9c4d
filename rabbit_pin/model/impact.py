"""The swing foot's strike: an inelastic, non-slipping impact, then the legs swap roles.

With the robot free (floating base) during the strike, M (v+ - v-) = J_sw^T F and J_sw v+ = 0
(the striking foot stops), the old stance foot carrying no impulse. At a fixed configuration
this is linear in the pre-impact velocity: :class:`ImpactMap` holds the constant matrices
(dq+ = L dq-, impulse = K dq-, old stance foot velocity = V dq-) that periodic steps use.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import InvalidArgumentError
from .coordinates import as_samples, other_leg

if TYPE_CHECKING:
    from .biped import Biped


@dataclass(frozen=True)
class Impact:
    """An inelastic, non-slipping swing-foot strike, relabeled.

    Attributes
    ----------
    q, dq : (5,) arrays
        Post-impact state in paper coordinates of the new stance leg (the old swing leg).
    stance : str
        The new stance leg.
    impulse : (2,) array [N s]
        Impulse of the ground on the striking foot, world frame.
    q_pin, v_minus, v_plus : arrays
        Pinocchio configuration (old stance foot at the origin) and velocities around the strike.
    liftoff_velocity : (2,) array [m/s]
        Velocity of the old stance foot right after the strike (it must rise, z > 0, for the
        no-double-support assumption to hold).
    """

    q: np.ndarray
    dq: np.ndarray
    stance: str
    impulse: np.ndarray
    q_pin: np.ndarray
    v_minus: np.ndarray
    v_plus: np.ndarray
    liftoff_velocity: np.ndarray


def impact(robot: Biped, q: object, dq: object, stance: str = "left") -> Impact:
    """Inelastic, non-slipping impact of the swing foot, then relabeling.

    The robot is free (floating base) during the strike: M (v+ - v-) = J_sw^T F_imp with
    J_sw v+ = 0, J_sw the swing foot's x-z Jacobian. The old stance foot carries no impulse.

    Parameters
    ----------
    q, dq : (5,) arrays
        Pre-impact state, paper coordinates of ``stance`` (stance foot at rest).

    Returns
    -------
    Impact
    """
    qs, single = as_samples(q, "q", 5)
    dqs, _ = as_samples(dq, "dq", 5)
    if not single or qs.shape != dqs.shape:
        raise InvalidArgumentError(
            f"impact takes one state: q {np.shape(q)}, dq {np.shape(dq)}; expected (5,) each"
        )
    model, data = robot.model, robot.data
    x = robot.configuration(qs[0], stance)
    vm = robot.velocity(qs[0], dqs[0], stance)
    new = other_leg(stance)
    pp = robot.planar_points
    angles = x[None, 2:]
    jac = pp.jacobians(angles)[0]
    nv = model.nv

    def foot_jacobian(leg: str) -> np.ndarray:
        J = np.zeros((2, nv))
        J[:, :2] = np.eye(2)
        J[:, 2:] = jac[pp.index(f"{leg}_foot")]
        return J

    Jsw = foot_jacobian(new)
    M = pin.crba(model, data, x)
    kkt = np.block([[M, -Jsw.T], [Jsw, np.zeros((2, 2))]])
    sol = np.linalg.solve(kkt, np.concatenate((M @ vm, np.zeros(2))))
    vp, impulse = sol[:nv], sol[nv:]
    q_new, dq_new = robot.paper_coordinates(x, vp, new)
    return Impact(
        q=q_new,
        dq=dq_new,
        stance=new,
        impulse=impulse,
        q_pin=x,
        v_minus=vm,
        v_plus=vp,
        liftoff_velocity=foot_jacobian(stance) @ vp,
    )


@dataclass(frozen=True)
class ImpactMap:
    """The strike at a fixed configuration: everything linear in the pre-impact velocity."""

    L: np.ndarray  # (5, 5): dq+ (relabeled) = L dq-
    K: np.ndarray  # (2, 5): impulse on the robot (F_x, F_z) [N s] = K dq-
    V: np.ndarray  # (2, 5): velocity of the old stance foot after the strike = V dq-
    q_plus: np.ndarray  # (5,): relabeled post-impact configuration

    @classmethod
    def at(cls, robot, q: np.ndarray, stance: str) -> ImpactMap:
        cols = [impact(robot, q, e, stance) for e in np.eye(5)]
        return cls(
            L=np.column_stack([c.dq for c in cols]),
            K=np.column_stack([c.impulse for c in cols]),
            V=np.column_stack([c.liftoff_velocity for c in cols]),
            q_plus=cols[0].q,
        )


@dataclass(frozen=True)
class ImpactJacobian:
    """A strike and its derivatives with respect to the pre-impact state (paper coordinates).

    The strike of a step whose end posture is a decision variable (a free posture) moves with
    q(T) as well as with dq(T): with angles = A q + angles0 and K(q) [v+; F] = [M v-; 0],
    K = [[M, -J_sw^T], [J_sw, 0]], differentiating gives

        K d[v+; F]/d angles = [dM/d angles (v- - v+) + M dv-/d angles + d(J_sw^T F)/d angles;
                               -d(J_sw v+)/d angles]

    where dM/d angles . w is d RNEA(x, 0, w)/dx - d g/dx (Pinocchio's derivatives), and the
    foot terms are the closed-form planar ones (:mod:`.kinematics`, R(c_k . angles) r_k):
    d(J w)/d angles = -sum_k r_k (c_k . w) c_k^T and d(J^T f)/d angles = -sum_k (f . r_k) c_k
    c_k^T; v- = [-J_st A dq; A dq]. In dq- everything is linear (:class:`ImpactMap`).

    Attributes
    ----------
    impact : Impact
    dq_plus_dq, L : (5, 5) arrays
        d dq+ / d q- and d dq+ / d dq- (dq+ relabeled, the new stance's coordinates).
    impulse_dq, K : (2, 5) arrays
        d impulse / d q- and d impulse / d dq- [N s / rad, N s^2 / rad].
    liftoff_dq, V : (2, 5) arrays
        d (old stance foot velocity after the strike) / d q- and / d dq-.
    """

    impact: Impact
    dq_plus_dq: np.ndarray
    L: np.ndarray
    impulse_dq: np.ndarray
    K: np.ndarray
    liftoff_dq: np.ndarray
    V: np.ndarray


def _foot_chain(robot: Biped, angles: np.ndarray, point: str) -> tuple[np.ndarray, np.ndarray]:
    """The terms (c_k rows (k, n), rotated r_k (k, 2)) of a model point's planar chain."""
    pp = robot.planar_points
    keep = pp.incidence[pp.index(point)] > 0
    return pp.angle_rows[keep], pp.terms(angles[None])[0, keep]


def impact_jacobian(robot: Biped, q: object, dq: object, stance: str = "left") -> ImpactJacobian:
    """:func:`impact` and its derivatives with respect to q- and dq- (:class:`ImpactJacobian`)."""
    from .kinematics import perp

    imp = impact(robot, q, dq, stance)
    model, data = robot.model, robot.data
    nv = model.nv
    m = robot.stance_map(stance)
    new = robot.stance_map(other_leg(stance))
    x, vm, vp, F = imp.q_pin, imp.v_minus, imp.v_plus, imp.impulse
    angles, wm, wp = x[2:], vm[2:], vp[2:]
    c_st, r_st = _foot_chain(robot, angles, m.point_names["stance_foot"])
    c_sw, r_sw = _foot_chain(robot, angles, m.point_names["swing_foot"])

    def full(c, r):  # the foot's (2, nv) Jacobian: base translation, then the angles
        return np.hstack((np.eye(2), perp(r).T @ c))

    def d_jw(c, r, w):  # d (J w) / d angles at fixed w, (2, n)
        return -(r.T * (c @ w)) @ c

    J_st, J_sw = full(c_st, r_st), full(c_sw, r_sw)
    M = pin.crba(model, data, x).copy()
    kkt = np.block([[M, -J_sw.T], [J_sw, np.zeros((2, 2))]])
    w = vm - vp
    dmw = pin.computeRNEADerivatives(model, data, x, np.zeros(nv), w)[0].copy()
    dmw -= pin.computeGeneralizedGravityDerivatives(model, data, x).copy()
    dvm = np.zeros((nv, nv - 2))
    dvm[:2] = -d_jw(c_st, r_st, wm)  # v-'s base part is -J_st w-
    top = dmw[:, 2:] + M @ dvm
    top[2:] -= (c_sw.T * (r_sw @ F)) @ c_sw  # + d(J_sw^T F)/d angles
    rhs = np.vstack((top, -d_jw(c_sw, r_sw, wp)))
    dy = np.linalg.solve(kkt, rhs) @ m.A  # d [v+; F] / d q
    dvm_ddq = np.vstack((-J_st[:, 2:] @ m.A, m.A))
    dy_ddq = np.linalg.solve(kkt, np.vstack((M @ dvm_ddq, np.zeros((2, 5)))))
    lift = d_jw(c_st, r_st, wp) @ m.A + J_st @ dy[:nv]
    return ImpactJacobian(
        impact=imp,
        dq_plus_dq=new.A_inv @ dy[2:nv],
        L=new.A_inv @ dy_ddq[2:nv],
        impulse_dq=dy[nv:],
        K=dy_ddq[nv:],
        liftoff_dq=lift,
        V=J_st @ dy_ddq[:nv],
    )
