"""Single-support dynamics in the paper's coordinates, computed with Pinocchio.

With the stance foot pinned, the Pinocchio state (x_pin, v_pin, a_pin) is a function of the paper
state (q, dq, ddq) (:class:`~rabbit_pin.model.Biped` builds it: angles = A q + angles0, the base
placed and moved so the foot has zero velocity and acceleration). Pinocchio's RNEA on the floating
model then gives tau_pin = M a + h, whose base rows are the contact force (the base x and z joints
are world-frame translations at the root, so the foot Jacobian's base block is the identity):

    grf = tau_pin[0:2]
    tau = J_phi^T tau_pin = A^T (tau_pin[2:] - J_f^T grf)      (generalized forces conjugate to q)

where J_phi = d(x_pin)/dq = [-J_f A; A] and J_f is the foot's x-z Jacobian w.r.t. angles.
tau[0] is tau_v (the ankle torque the ground would have to supply) and tau[1:] is u.
The derivatives chain Pinocchio's ``computeRNEADerivatives`` with the closed-form planar
kinematics of the foot (:mod:`rabbit_pin.model.kinematics`): writing the foot as
sum_k R(c_k . angles) r_k,

    v_b = -J_f dangles,  a_b = -(J_f ddangles + dJ_f dangles),
    d v_b / d angles = sum_k r_k w_k c_k^T,            w_k = c_k . dangles
    d a_b / d angles = sum_k (r_k b_k + P r_k w_k^2) c_k^T,  b_k = c_k . ddangles
    d a_b / d dangles = 2 d v_b / d angles,   d v_b / d dangles = d a_b / d ddangles = -J_f
    d (J_f^T g) / d angles = -sum_k (g . r_k) c_k c_k^T
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..errors import InvalidArgumentError
from .coordinates import as_samples
from .kinematics import perp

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
    qs, single = as_samples(q, "q", 5)
    dqs, s2 = as_samples(dq, "dq", 5)
    ddqs, s3 = as_samples(ddq, "ddq", 5)
    if not (qs.shape == dqs.shape == ddqs.shape):
        raise InvalidArgumentError(
            f"q, dq, ddq have shapes {qs.shape}, {dqs.shape}, {ddqs.shape}; expected the same"
        )
    return qs, dqs, ddqs, single


class _FootTerms:
    """The stance foot's planar terms at a batch of states (see the module docstring)."""

    def __init__(self, robot: Biped, stance: str, angles, dth, ddth) -> None:
        pp = robot.planar_points
        f = pp.index(robot.stance_map(stance).point_names["stance_foot"])
        keep = pp.incidence[f] > 0
        self.c = pp.angle_rows[keep]  # (k, n)
        self.r = pp.terms(angles)[:, keep]  # (N, k, 2)
        self.pr = perp(self.r)
        self.w = dth @ self.c.T  # (N, k)
        self.b = None if ddth is None else ddth @ self.c.T
        self.J = np.einsum("nki,kj->nij", self.pr, self.c)  # (N, 2, n)

    def base_velocity(self) -> np.ndarray:
        return -np.einsum("nki,nk->ni", self.pr, self.w)

    def base_acceleration(self) -> np.ndarray:
        return -(
            np.einsum("nki,nk->ni", self.pr, self.b) - np.einsum("nki,nk->ni", self.r, self.w**2)
        )


@functools.cache
def _upper(nv: int) -> np.ndarray:
    """The (nv, nv) mask of the upper triangle, diagonal included (built once per nv)."""
    return np.triu(np.ones((nv, nv), dtype=bool))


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
    m = robot.stance_map(stance)
    A = m.A
    angles = qs @ A.T + m.angles0
    dth, ddth = dqs @ A.T, ddqs @ A.T
    ft = _FootTerms(robot, stance, angles, dth, ddth)
    n = len(qs)
    nv = robot.model.nv
    # The base translation does not enter RNEA (uniform gravity), so it is left at 0.
    x = np.concatenate((np.zeros((n, 2)), angles), axis=1)
    v = np.concatenate((ft.base_velocity(), dth), axis=1)
    a = np.concatenate((ft.base_acceleration(), ddth), axis=1)
    model, data = robot.model, robot.data
    if not derivatives:
        tau_pin = np.empty((n, nv))
        for i, (xi, vi, ai) in enumerate(zip(list(x), list(v), list(a), strict=True)):
            tau_pin[i] = pin.rnea(model, data, xi, vi, ai)
    else:
        # d tau_pin / d x_pin, d v_pin, d a_pin (= the mass matrix), and tau_pin in the
        # first row of a fourth block: one preallocated array, rows of Python lists (the
        # per-sample overhead is most of the loop's time next to Pinocchio's)
        buf = np.empty((n, 4, nv, nv))
        rnea_derivatives = pin.computeRNEADerivatives
        for i, (xi, vi, ai) in enumerate(zip(list(x), list(v), list(a), strict=True)):
            o = buf[i]
            o[0], o[1], o[2] = rnea_derivatives(model, data, xi, vi, ai)
            o[3, 0] = data.tau
        d_dx, d_dv, mass, tau_pin = buf[:, 0], buf[:, 1], buf[:, 2], buf[:, 3, 0]
        # computeRNEADerivatives fills only the upper triangle of M before Pinocchio 4.1 (the
        # whole of it in 4.1): the lower one is taken from the upper one.
        mass = np.where(_upper(nv), mass, np.swapaxes(mass, 1, 2))
    grf = tau_pin[:, :2]
    tau = (tau_pin[:, 2:] - np.einsum("nij,ni->nj", ft.J, grf)) @ A
    if not derivatives:
        return InverseDynamics(tau[0], grf[0]) if single else InverseDynamics(tau, grf)

    dtau_dq, dtau_dv, dtau_da, dgrf_dq, dgrf_dv, dgrf_da = _paper_derivatives(
        ft, A, grf, d_dx, d_dv, mass
    )
    out = (tau, grf, dtau_dq, dtau_dv, dtau_da, dgrf_dq, dgrf_dv, dgrf_da)
    if single:
        out = tuple(o[0] for o in out)
    return InverseDynamics(*out)


def _paper_derivatives(ft: _FootTerms, A: np.ndarray, grf, d_dx, d_dv, mass) -> tuple:
    """d tau / d (q, dq, ddq) and d grf / d (q, dq, ddq) in paper coordinates, from RNEA's
    derivatives in Pinocchio's and the foot's closed-form kinematics (module docstring).

    The three partials are computed side by side, as the column blocks of one (N, nv, 3n)
    array, and the constant maps A by 2-D products (stacks of small matrices multiply slowly)."""
    J = ft.J
    N, n = J.shape[0], J.shape[2]
    rT = np.swapaxes(ft.r, 1, 2)  # (N, 2, k)
    rc = (rT * ft.w[:, None, :]) @ ft.c  # sum r w c^T = d v_b / d angles
    dab_dth = (rT * ft.b[:, None, :]) @ ft.c + (
        np.swapaxes(ft.pr, 1, 2) * (ft.w**2)[:, None, :]
    ) @ ft.c
    # T = d tau_pin / d (angles, dangles, ddangles) with the base's dependence on them:
    # the joint blocks plus [Vb Mb] @ [[dvb_dth, -J, 0], [dab_dth, 2 rc, -J]]. (Vb's terms are
    # ~1e-15: RNEA is Galilean invariant under the world-frame prismatic base; they are kept,
    # so that the arithmetic, and the optimizer's path, stay what they were.)
    T = np.concatenate((d_dx[:, :, 2:], d_dv[:, :, 2:], mass[:, :, 2:]), axis=2)
    base = np.zeros((N, 4, 3 * n))
    base[:, :2, :n], base[:, :2, n : 2 * n] = rc, -J
    base[:, 2:, :n], base[:, 2:, n : 2 * n], base[:, 2:, 2 * n :] = dab_dth, 2.0 * rc, -J
    T += np.concatenate((d_dv[:, :, :2], mass[:, :, :2]), axis=2) @ base
    # paper: tau = A^T (tau_pin[2:] - J^T grf), grf = tau_pin[:2]; right-multiplied by A
    inner = T[:, 2:] - np.swapaxes(J, 1, 2) @ T[:, :2]  # (N, n, 3n)
    right = (inner.reshape(-1, n) @ A).reshape(N, n, 3 * n)
    dtau = (np.swapaxes(right, 1, 2).reshape(-1, n) @ A).reshape(N, 3 * n, n)
    dtau = np.swapaxes(dtau, 1, 2)  # A^T right
    dgrf = (T[:, :2].reshape(-1, n) @ A).reshape(N, 2, 3 * n)
    # d (J^T g) / d angles = -sum_k (g . r_k) c_k c_k^T, in paper coordinates
    gr = np.einsum("ni,nki->nk", grf, ft.r)  # g . r_k
    ca = ft.c @ A  # (k, n)
    hess = (gr @ (ca[:, :, None] * ca[:, None, :]).reshape(len(ca), -1)).reshape(N, n, n)
    dtau_dq = dtau[:, :, :n] + hess
    return (
        dtau_dq,
        dtau[:, :, n : 2 * n],
        dtau[:, :, 2 * n :],
        dgrf[:, :, :n],
        dgrf[:, :, n : 2 * n],
        dgrf[:, :, 2 * n :],
    )


def mass_matrix(robot: Biped, q: np.ndarray, stance: str = "left") -> np.ndarray:
    """The pinned robot's mass matrix in paper coordinates, J_phi^T M J_phi, (N, 5, 5)."""
    m = robot.stance_map(stance)
    angles = q @ m.A.T + m.angles0
    ft = _FootTerms(robot, stance, angles, np.zeros_like(angles), None)
    out = np.empty((len(q), 5, 5))
    for i in range(len(q)):
        x = np.concatenate((np.zeros(2), angles[i]))
        M = pin.crba(robot.model, robot.data, x)
        jphi = np.vstack((-ft.J[i] @ m.A, m.A))
        out[i] = jphi.T @ M @ jphi
    return out


def forward_dynamics(
    robot: Biped,
    q: object,
    dq: object,
    u: object,
    stance: str = "left",
    tau_v: object = 0.0,
) -> ForwardDynamics:
    """Accelerations in single support: J_phi^T M J_phi ddq = (tau_v, u) - bias.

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
    bias = inverse_dynamics(robot, qs, dqs, np.zeros_like(qs), stance).tau
    target = np.concatenate((tv[:, None], us), axis=1)
    ddq = np.linalg.solve(mass_matrix(robot, qs, stance), (target - bias)[..., None])[..., 0]
    grf = inverse_dynamics(robot, qs, dqs, ddq, stance).grf
    return ForwardDynamics(ddq[0], grf[0]) if single else ForwardDynamics(ddq, grf)
