"""Single-support dynamics in the paper's coordinates, computed with Pinocchio.

Every function here evaluates the robot's *rooted* model for the stance leg
(:func:`rabbit_pin.model.pinned.pinned_models`): the same bodies hung from the stance foot
behind two world-aligned prismatic joints (x, z), then five revolute joints whose angles are the
paper's q. Its joint vector is (0, 0, q), so with the prismatic joints at rest (the foot
pinned) Pinocchio's RNEA returns

    (grf, tau) = (F_x, F_z, tau_v, u2, u3, u4, u5)

(the prismatic rows are the ground's force on the foot, world frame; tau is conjugate to q),
and ``computeRNEADerivatives`` gives their derivatives with respect to q, dq and ddq as the
columns 2: of its three matrices: no base terms and no change of coordinates. One Pinocchio
call per sample, looped over preallocated inputs (:class:`~rabbit_pin.model.pinned.
RootedBatch`); a single sample without derivatives takes one ``pin.rnea``
(:meth:`~rabbit_pin.model.pinned.PinnedStance.inverse`).

The robot's own floating-base model (``robot.model``) gives the same quantities by another
route; the tests check them against it (Pinocchio's contact KKT, momentum balance), against the
independent sympy model, and the derivatives against finite differences.
"""

from __future__ import annotations

import threading
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import InvalidArgumentError
from .coordinates import as_samples, check_stance
from .pinned import PinnedStance

if TYPE_CHECKING:
    from .biped import Biped


@dataclass(frozen=True)
class InverseDynamics:
    """Contact inverse dynamics along one sample or a trajectory (paper coordinates).

    Attributes
    ----------
    tau : (5,) or (N, 5) array [N m]
        Generalized forces conjugate to q; ``tau[..., 0]`` is tau_v, ``tau[..., 1:]`` is u.
    grf : (2,) or (N, 2) array [N]
        (F_x, F_z), force of the ground on the stance foot, world frame.
    dtau_dq, dtau_dv, dtau_da : (5, 5) or (N, 5, 5) arrays, or None
        d tau / d q, d tau / d dq, d tau / d ddq (only with ``derivatives=True``).
    dgrf_dq, dgrf_dv, dgrf_da : (2, 5) or (N, 2, 5) arrays, or None
    """

    tau: np.ndarray
    grf: np.ndarray
    dtau_dq: np.ndarray | None = None
    dtau_dv: np.ndarray | None = None
    dtau_da: np.ndarray | None = None
    dgrf_dq: np.ndarray | None = None
    dgrf_dv: np.ndarray | None = None
    dgrf_da: np.ndarray | None = None

    @property
    def u(self) -> np.ndarray:
        """Motor torques (tau2..tau5), (4,) or (N, 4) [N m]."""
        return self.tau[..., 1:]

    @property
    def tau_v(self) -> np.ndarray:
        """Zero-dynamics residual tau1, () or (N,) [N m]."""
        return self.tau[..., 0]


@dataclass(frozen=True)
class ForwardDynamics:
    """Single-support forward dynamics result.

    Attributes
    ----------
    ddq : (5,) or (N, 5) array [rad/s^2]
    grf : (2,) or (N, 2) array [N]
    """

    ddq: np.ndarray
    grf: np.ndarray


def _states(q: object, dq: object, ddq: object) -> tuple[np.ndarray, ...]:
    """(q, dq, ddq) as float (N, 5) arrays, and whether they were one sample (5,) each."""
    if (
        type(q) is type(dq) is type(ddq) is np.ndarray
        and q.dtype == dq.dtype == ddq.dtype == np.float64
        and q.shape == dq.shape == ddq.shape
        and q.shape[-1:] == (5,)
        and q.ndim <= 2
        and np.isfinite(q).all()
        and np.isfinite(dq).all()
        and np.isfinite(ddq).all()
    ):  # the usual case, checked without copies; the others below, with their messages
        if q.ndim == 1:
            return q[None], dq[None], ddq[None], True
        return q, dq, ddq, False
    qs, single = as_samples(q, "q", 5)
    dqs, s2 = as_samples(dq, "dq", 5)
    ddqs, s3 = as_samples(ddq, "ddq", 5)
    if not (qs.shape == dqs.shape == ddqs.shape):
        raise InvalidArgumentError(
            f"q, dq, ddq have shapes {qs.shape}, {dqs.shape}, {ddqs.shape}; expected the same"
        )
    return qs, dqs, ddqs, single


#: robot -> {(stance, thread): PinnedStance}, built on first use (weak: a robot dropped drops
#: its models; one per thread, as each holds the buffers and pin.Data of its evaluations).
_PINNED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def pinned(robot: Biped, stance: str) -> PinnedStance:
    """The robot's pinned-stance models for ``stance``, built once per robot, stance and
    thread."""
    per = _PINNED.get(robot)
    if per is None:
        per = _PINNED[robot] = {}
    key = (stance, threading.get_ident())
    p = per.get(key)
    if p is None:
        p = per[key] = PinnedStance(robot, check_stance(stance))
    return p


def inverse_dynamics(
    robot: Biped,
    q: object,
    dq: object,
    ddq: object,
    stance: str = "left",
    derivatives: bool = False,
) -> InverseDynamics:
    """Contact inverse dynamics with the stance foot pinned.

    Parameters
    ----------
    robot : Biped
    q, dq, ddq : (5,) or (N, 5) arrays [rad, rad/s, rad/s^2]
        Paper coordinates and their time derivatives.
    stance : "left" or "right"
    derivatives : bool
        Also return the analytic derivatives w.r.t. q, dq and ddq.

    Returns
    -------
    InverseDynamics
    """
    qs, dqs, ddqs, single = _states(q, dq, ddq)
    p = pinned(robot, stance)
    if derivatives:
        idd, _ = _with_partials(p, qs, dqs, ddqs)
        if single:
            return InverseDynamics(*(getattr(idd, f)[0] for f in _FIELDS))
        return idd
    if single:
        tau, grf = p.inverse(qs[0], dqs[0], ddqs[0])
        return InverseDynamics(tau, grf)  # views of the fresh array pin.rnea returns
    t = p.batch.rnea(qs, dqs, ddqs)
    return InverseDynamics(t[:, 2:], t[:, :2])


_FIELDS = ("tau", "grf", "dtau_dq", "dtau_dv", "dtau_da", "dgrf_dq", "dgrf_dv", "dgrf_da")


def inverse_dynamics_partials(
    robot: Biped, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, stance: str
) -> tuple[InverseDynamics, np.ndarray]:
    """The contact inverse dynamics with derivatives at samples (N, 5), and those derivatives
    side by side, for the chain rule of a whole trajectory (:class:`rabbit_pin.motion.Dynamics`).

    Returns
    -------
    idd : InverseDynamics
        Its derivative fields are views of ``partials``.
    partials : (N, 7, 15) array
        Rows (F_x, F_z, tau1..tau5), columns d/dq (0:5), d/d dq (5:10), d/d ddq (10:15).
    """
    qs, dqs, ddqs, _ = _states(q, dq, ddq)
    return _with_partials(pinned(robot, stance), qs, dqs, ddqs)


def _with_partials(p: PinnedStance, q, dq, ddq) -> tuple[InverseDynamics, np.ndarray]:
    t, partials = p.batch.derivatives(q, dq, ddq)  # (N, 7), (N, 7, 15)
    grf, tau = t[:, :2], t[:, 2:]
    P, G = partials[:, 2:], partials[:, :2]
    idd = InverseDynamics(
        tau, grf, P[..., :5], P[..., 5:10], P[..., 10:], G[..., :5], G[..., 5:10], G[..., 10:]
    )
    return idd, partials


def mass_matrix(robot: Biped, q: np.ndarray, stance: str = "left") -> np.ndarray:
    """The pinned robot's mass matrix in paper coordinates, (N, 5, 5) for q (N, 5): the
    rooted model's, one ``pin.crba`` per sample."""
    p = pinned(robot, stance)
    model, data = p.rooted, p.rooted.createData()
    x = np.zeros(model.nq)
    out = np.empty((len(q), 5, 5))
    for i, qi in enumerate(q):
        x[2:] = qi
        out[i] = pin.crba(model, data, x)[2:, 2:]
    # before Pinocchio 4.1 crba fills only the upper triangle: mirror it
    return np.triu(out) + np.swapaxes(np.triu(out, 1), 1, 2)


def forward_dynamics(
    robot: Biped,
    q: object,
    dq: object,
    u: object,
    stance: str = "left",
    tau_v: object = 0.0,
) -> ForwardDynamics:
    """Accelerations in single support: M_q ddq = (tau_v, u) - bias, one ``pin.aba`` on the
    pinned model and one ``pin.rnea`` (the ground force) per sample
    (:meth:`~rabbit_pin.model.pinned.PinnedStance.forward`).

    Parameters
    ----------
    q, dq : (5,) or (N, 5) arrays
    u : (4,) or (N, 4) array [N m]
        Motor torques (tau2..tau5 in paper coordinates).
    tau_v : float or (N,) array [N m]
        Torque at the stance foot; 0 for RABBIT (no ankle motor).

    Returns
    -------
    ForwardDynamics
    """
    qs, dqs, _, single = _states(q, dq, np.zeros_like(np.asarray(q, dtype=float)))
    us, _ = as_samples(u, "u", 4)
    if len(us) != len(qs):
        raise InvalidArgumentError(f"u has {len(us)} samples; expected {len(qs)} like q")
    tv = np.broadcast_to(np.asarray(tau_v, dtype=float), (len(qs),))
    p = pinned(robot, stance)
    ddq, grf = np.empty_like(qs), np.empty((len(qs), 2))
    for i in range(len(qs)):
        ddq[i], grf[i] = p.forward(qs[i], dqs[i], us[i], float(tv[i]))
    return ForwardDynamics(ddq[0], grf[0]) if single else ForwardDynamics(ddq, grf)
