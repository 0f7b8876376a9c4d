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
