"""Independent sympy reference model of the planar five-link biped (test oracle).

This module re-derives, from scratch and without Pinocchio, the equations of motion of the
five-link planar biped described in ``CONVENTIONS.md``:

- the pinned single-support model in the paper's relative coordinates
  ``q = (q1, ..., q5)``: ``tau = M(q) ddq + h(q, dq)`` with ``tau`` conjugate to ``q``;
- the ground reaction force on the stance foot, from total linear momentum balance;
- the total mechanical energy;
- a floating-base model in ``(x_foot, z_foot, q1, ..., q5)`` for the swing-foot impact map
  and the angular momentum about an arbitrary world point.

Geometry (sagittal plane, x forward, z up, ``e(phi) = (sin phi, cos phi)`` in ``(x, z)``)::

    phi1 = q1                (stance tibia, foot -> knee)
    phi2 = q1 - q2           (stance femur, knee -> hip)
    phi3 = q1 - q2 - q3      (torso, hip -> head)
    phi4 = phi3 - q4         (swing femur, knee -> hip)
    phi5 = phi4 + q5         (swing tibia, foot -> knee)

A positive ``phi`` is a positive rotation about +y (from +z toward +x), so the angular velocity
of a segment about +y is ``d(phi)/dt``, and the planar cross product is
``(r x v)_y = r_z v_x - r_x v_z``.

The symbolic derivation is done once per process with symbolic parameters; the parameter
values are only bound when a :class:`ReferenceBiped` is created (cached per
:class:`PlanarBipedParams`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import astuple, dataclass
from typing import ClassVar

import numpy as np
import sympy as sp

__all__ = [
    "PlanarBipedParams",
    "RABBIT",
    "POINT_NAMES",
    "ReferenceBiped",
    "relabel",
    "reference_biped",
    "segment_angles",
]

POINT_NAMES: tuple[str, ...] = (
    "stance_foot",
    "stance_knee",
    "hip",
    "head",
    "swing_knee",
    "swing_foot",
)
"""Names of the points returned by :meth:`ReferenceBiped.points`, in order."""


@dataclass(frozen=True)
class PlanarBipedParams:
    """Inertial and geometric parameters of the planar five-link biped.

    Parameters
    ----------
    torso_mass, femur_mass, tibia_mass : float
        Segment masses [kg] (one femur, one tibia; the legs are identical).
    torso_inertia, femur_inertia, tibia_inertia : float
        Moments of inertia about the segment COM, y axis [kg m^2].
    torso_length, femur_length, tibia_length : float
        Segment lengths [m] (hip -> head, hip -> knee, knee -> foot).
    torso_com, femur_com, tibia_com : float
        COM distance [m] from the proximal joint of the physical tree: torso COM is
        ``torso_com`` from the hip toward the head, femur COM ``femur_com`` from the hip toward
        the knee, tibia COM ``tibia_com`` from the knee toward the foot.
    gravity : float
        Gravitational acceleration [m/s^2], acting along -z.
    """

    torso_mass: float
    torso_inertia: float
    torso_length: float
    torso_com: float
    femur_mass: float
    femur_inertia: float
    femur_length: float
    femur_com: float
    tibia_mass: float
    tibia_inertia: float
    tibia_length: float
    tibia_com: float
    gravity: float = 9.81

    RABBIT: ClassVar[PlanarBipedParams]

    @classmethod
    def rabbit(cls) -> PlanarBipedParams:
        """Return the RABBIT parameters of the paper's Table 1 (total mass 40 kg)."""
        return cls(
            torso_mass=20.0,
            torso_inertia=2.22,
            torso_length=0.625,
            torso_com=0.2,
            femur_mass=6.8,
            femur_inertia=1.08,
            femur_length=0.4,
            femur_com=0.163,
            tibia_mass=3.2,
            tibia_inertia=0.93,
            tibia_length=0.4,
            tibia_com=0.128,
        )

    @property
    def total_mass(self) -> float:
        """Total mass [kg]: torso + 2 femurs + 2 tibias."""
        return self.torso_mass + 2.0 * (self.femur_mass + self.tibia_mass)

    def as_array(self) -> np.ndarray:
        """Return the 13 parameters as a float array, in field order, shape (13,)."""
        return np.array(astuple(self), dtype=float)


RABBIT = PlanarBipedParams.rabbit()
PlanarBipedParams.RABBIT = RABBIT


def segment_angles(q: np.ndarray) -> np.ndarray:
    """Absolute segment angles ``phi1..phi5`` [rad] from paper coordinates.

    Parameters
    ----------
    q : array_like, shape (5,)
        Paper coordinates ``(q1, ..., q5)`` [rad].

    Returns
    -------
    numpy.ndarray, shape (5,)
        ``(phi1, ..., phi5)``: stance tibia, stance femur, torso, swing femur, swing tibia.
    """
    q1, q2, q3, q4, q5 = np.asarray(q, dtype=float)
    phi3 = q1 - q2 - q3
    phi4 = phi3 - q4
    return np.array([q1, q1 - q2, phi3, phi4, phi4 + q5])


def relabel(q: np.ndarray) -> np.ndarray:
    """Swap the legs' roles at impact: ``q+ = (phi5, q5, -q4, -q3, q2)``.

    Parameters
    ----------
    q : array_like, shape (5,)
        Pre-impact paper coordinates [rad].

    Returns
    -------
    numpy.ndarray, shape (5,)
        Post-impact paper coordinates [rad], with ``phi5 = q1 - q2 - q3 - q4 + q5``.
    """
    q1, q2, q3, q4, q5 = np.asarray(q, dtype=float)
    return np.array([q1 - q2 - q3 - q4 + q5, q5, -q4, -q3, q2])


# --------------------------------------------------------------------------------------------
# Symbolic derivation (done once, with symbolic parameters)
# --------------------------------------------------------------------------------------------


def _e(phi: sp.Expr) -> sp.Matrix:
    return sp.Matrix([sp.sin(phi), sp.cos(phi)])


def _cross_y(r: sp.Matrix, v: sp.Matrix) -> sp.Expr:
    """``(r x v)_y = r_z v_x - r_x v_z`` for planar (x, z) vectors."""
    return r[1] * v[0] - r[0] * v[1]


_Terms = tuple[tuple[sp.Expr, sp.Expr], ...]
"""A point of the chain as ``base + sum_k c_k e(phi_k)``: the pairs ``(c_k, phi_k)``."""


@dataclass(frozen=True)
class _Bodies:
    """Symbolic kinematics of the five segments with the stance foot at ``base``."""

    base: sp.Matrix  # (2,) stance foot position
    masses: tuple[sp.Expr, ...]
    inertias: tuple[sp.Expr, ...]
    coms: tuple[_Terms, ...]
    angles: tuple[sp.Expr, ...]
    points: dict[str, _Terms]

    def position(self, terms: _Terms) -> sp.Matrix:
        """World position ``base + sum_k c_k e(phi_k)``, shape (2, 1)."""
        out = sp.Matrix(self.base)
        for c, phi in terms:
            out += c * _e(phi)
        return out


def _bodies(q: sp.Matrix, base: sp.Matrix, p: sp.Matrix) -> _Bodies:
    """Segment COMs, angles and named points, with the stance foot at ``base``."""
    m_T, I_T, l_T, d_T, m_f, I_f, l_f, d_f, m_t, I_t, l_t, d_t, _ = p
    q1, q2, q3, q4, q5 = q
    phi1 = q1
    phi2 = q1 - q2
    phi3 = q1 - q2 - q3
    phi4 = phi3 - q4
    phi5 = phi4 + q5

    stance_foot: _Terms = ()
    stance_knee = (*stance_foot, (l_t, phi1))
    hip = (*stance_knee, (l_f, phi2))
    head = (*hip, (l_T, phi3))
    swing_knee = (*hip, (-l_f, phi4))
    swing_foot = (*swing_knee, (-l_t, phi5))

    coms = (
        (*stance_knee, (-d_t, phi1)),  # stance tibia: d_t from the knee toward the foot
        (*hip, (-d_f, phi2)),  # stance femur: d_f from the hip toward the knee
        (*hip, (d_T, phi3)),  # torso: d_T from the hip toward the head
        (*hip, (-d_f, phi4)),  # swing femur
        (*swing_knee, (-d_t, phi5)),  # swing tibia
    )
    points = {
        "stance_foot": stance_foot,
        "stance_knee": stance_knee,
        "hip": hip,
        "head": head,
        "swing_knee": swing_knee,
        "swing_foot": swing_foot,
    }
    return _Bodies(
        base=base,
        masses=(m_t, m_f, m_T, m_f, m_t),
        inertias=(I_t, I_f, I_T, I_f, I_t),
        coms=coms,
        angles=(phi1, phi2, phi3, phi4, phi5),
        points=points,
    )


def _rate(expr: sp.Expr, coords: sp.Matrix, vel: sp.Matrix) -> sp.Expr:
    """Time derivative of ``expr(coords)``."""
    return sum((sp.diff(expr, c) * dc for c, dc in zip(coords, vel, strict=True)), sp.Integer(0))


def _mass_matrix(bodies: _Bodies, coords: sp.Matrix) -> sp.Matrix:
    """``M = d^2 T / d(dq)^2`` of ``T = sum 1/2 m |v_com|^2 + 1/2 I phi_dot^2``, compactly.

    With ``r = b + sum_k c_k e(phi_k)`` and ``e'(phi) = (cos phi, -sin phi)``, the COM
    Jacobian is ``J = B + sum_k c_k e'(phi_k) a_k`` (``B = db/dq``, ``a_k = dphi_k/dq``), so
    ``J^T J = B^T B + sum_k c_k (B^T e'_k a_k + a_k^T e'_k^T B)
    + sum_kl c_k c_l cos(phi_k - phi_l) a_k^T a_l``, using ``e'_k . e'_l = cos(phi_k - phi_l)``.
    Written this way ``M`` stays short, which keeps its derivatives cheap.
    """
    n = len(coords)
    jac_base = bodies.base.jacobian(coords)
    mass_matrix = sp.zeros(n, n)
    for m, inertia, terms, phi in zip(
        bodies.masses, bodies.inertias, bodies.coms, bodies.angles, strict=True
    ):
        grads = [(c, a, sp.Matrix([[sp.diff(a, s) for s in coords]])) for c, a in terms]
        jtj = jac_base.T * jac_base
        for c, a, grad in grads:
            cross = jac_base.T * sp.Matrix([sp.cos(a), -sp.sin(a)]) * grad
            jtj += c * (cross + cross.T)
            for c2, a2, grad2 in grads:
                jtj += c * c2 * sp.cos(a - a2) * (grad.T * grad2)
        grad_phi = sp.Matrix([[sp.diff(phi, s) for s in coords]])
        mass_matrix += m * jtj + inertia * (grad_phi.T * grad_phi)
    return mass_matrix


def _lagrange(
    bodies: _Bodies, coords: sp.Matrix, vel: sp.Matrix, p: sp.Matrix
) -> tuple[sp.Matrix, sp.Matrix]:
    """Mass matrix and bias ``h = C dq + G`` by Lagrange's equations.

    ``T = 1/2 dq^T M(q) dq``, ``V = g sum m z_com``; the Euler-Lagrange equations
    ``d/dt dT/d(dq) - dT/dq + dV/dq = tau`` give ``tau = M ddq + h`` with
    ``h = (dM/dt) dq - dT/dq + dV/dq``.
    """
    g = p[12]
    n = len(coords)
    mass_matrix = _mass_matrix(bodies, coords)
    potential = sum(
        (m * g * bodies.position(c)[1] for m, c in zip(bodies.masses, bodies.coms, strict=True)),
        sp.Integer(0),
    )
    dmass = [mass_matrix.diff(c) for c in coords]
    mdot = sp.zeros(n, n)
    for dm, dc in zip(dmass, vel, strict=True):
        mdot += dm * dc
    dT_dq = sp.Matrix([(vel.T * dm * vel)[0] / 2 for dm in dmass])
    dV_dq = sp.Matrix([sp.diff(potential, c) for c in coords])
    bias = mdot * vel - dT_dq + dV_dq
    return mass_matrix, bias


def _time_derivative(
    expr: sp.Matrix, coords: sp.Matrix, vel: sp.Matrix, acc: sp.Matrix
) -> sp.Matrix:
    """d/dt of ``expr(coords, vel)`` along a trajectory with the given velocity/acceleration."""
    out = sp.zeros(*expr.shape)
    for c, dc, ddc in zip(coords, vel, acc, strict=True):
        out += expr.diff(c) * dc + expr.diff(dc) * ddc
    return out


@functools.lru_cache(maxsize=1)
def _symbolic_functions() -> dict[str, Callable[..., np.ndarray]]:
    """Derive everything symbolically once and lambdify it (arguments end with params)."""
    p = sp.Matrix(sp.symbols("m_T I_T l_T d_T m_f I_f l_f d_f m_t I_t l_t d_t g", real=True))
    q = sp.Matrix(sp.symbols("q1:6", real=True))
    dq = sp.Matrix(sp.symbols("dq1:6", real=True))
    ddq = sp.Matrix(sp.symbols("ddq1:6", real=True))
    xb, zb, dxb, dzb = sp.symbols("x_b z_b dx_b dz_b", real=True)

    # Pinned model: stance foot at the origin.
    pinned = _bodies(q, sp.Matrix([0, 0]), p)
    mass, bias = _lagrange(pinned, q, dq, p)
    coms = [pinned.position(c) for c in pinned.coms]
    m_total = sum(pinned.masses)
    com = sum((m * c for m, c in zip(pinned.masses, coms, strict=True)), sp.zeros(2, 1))
    com = com / m_total
    com_vel = com.jacobian(q) * dq
    com_acc = _time_derivative(com_vel, q, dq, ddq)
    grf = m_total * com_acc - m_total * sp.Matrix([0, -p[12]])
    points = sp.Matrix.hstack(*[pinned.position(pinned.points[k]) for k in POINT_NAMES])
    # Energy straight from the COM velocities (not from the compact T used by _lagrange).
    kin = sp.Integer(0)
    pot = sp.Integer(0)
    for m, inertia, c, phi in zip(pinned.masses, pinned.inertias, coms, pinned.angles, strict=True):
        v = c.jacobian(q) * dq
        kin += m * (v.T * v)[0] / 2 + inertia * _rate(phi, q, dq) ** 2 / 2
        pot += m * p[12] * c[1]

    # Floating model: stance foot free at (x_b, z_b).
    q7 = sp.Matrix([xb, zb, *q])
    dq7 = sp.Matrix([dxb, dzb, *dq])
    free = _bodies(q, sp.Matrix([xb, zb]), p)
    mass7, bias7 = _lagrange(free, q7, dq7, p)
    jac_swing7 = free.position(free.points["swing_foot"]).jacobian(q7)
    jac_stance7 = free.position(free.points["stance_foot"]).jacobian(q7)

    point = sp.Matrix(sp.symbols("px pz", real=True))
    ang_mom = sp.Integer(0)
    for m, inertia, terms, phi in zip(
        free.masses, free.inertias, free.coms, free.angles, strict=True
    ):
        c = free.position(terms)
        v = c.jacobian(q7) * dq7
        ang_mom += m * _cross_y(c - point, v) + inertia * _rate(phi, q7, dq7)

    args_q = (q, p)
    args_qd = (q, dq, p)
    args_qdd = (q, dq, ddq, p)
    args7 = (q7, p)
    args7d = (q7, dq7, p)

    def lam(args: tuple[sp.Matrix, ...], expr: sp.Basic) -> Callable[..., np.ndarray]:
        return sp.lambdify(args, expr, modules="numpy", cse=True)

    return {
        "mass": lam(args_q, mass),
        "bias": lam(args_qd, bias),
        "gravity": lam(args_q, bias.subs(dict.fromkeys(dq, 0))),
        "energy": lam(args_qd, sp.Matrix([kin, pot])),
        "com": lam(args_q, com),
        "com_vel": lam(args_qd, com_vel),
        "com_acc": lam(args_qdd, com_acc),
        "grf": lam(args_qdd, grf),
        "points": lam(args_q, points),
        "mass7": lam(args7, mass7),
        "bias7": lam(args7d, bias7),
        "jac_swing7": lam(args7, jac_swing7),
        "jac_stance7": lam(args7, jac_stance7),
        "ang_mom": lam((q7, dq7, point, p), ang_mom),
    }


# --------------------------------------------------------------------------------------------
# Numeric model
# --------------------------------------------------------------------------------------------


def _vec(x: np.ndarray, n: int, name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {np.shape(x)}")
    return arr


class ReferenceBiped:
    """Numeric reference dynamics of the planar five-link biped.

    Parameters
    ----------
    params : PlanarBipedParams, optional
        Inertial and geometric parameters; RABBIT's by default.

    Notes
    -----
    All methods take one sample (1-D arrays) except :meth:`inverse_dynamics_batch`.
    Paper coordinates ``q``, ``dq``, ``ddq`` have shape (5,) [rad, rad/s, rad/s^2]; the
    floating-base coordinates ``q7 = (x_foot, z_foot, q1, ..., q5)`` have shape (7,), with
    ``(x_foot, z_foot)`` the world position [m] of the stance foot.
    """

    def __init__(self, params: PlanarBipedParams = RABBIT) -> None:
        self.params = params
        self._p = params.as_array()
        self._f = _symbolic_functions()

    # ---- pinned single-support model (paper coordinates) ---------------------------------

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Mass matrix ``M(q)`` of the pinned model, shape (5, 5) [kg m^2]."""
        return np.asarray(self._f["mass"](_vec(q, 5, "q"), self._p), dtype=float)

    def bias(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Bias ``h(q, dq) = C(q, dq) dq + G(q)`` of the pinned model, shape (5,) [N m]."""
        out = self._f["bias"](_vec(q, 5, "q"), _vec(dq, 5, "dq"), self._p)
        return np.asarray(out, dtype=float).reshape(5)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity term ``G(q) = dV/dq`` of the pinned model, shape (5,) [N m]."""
        return np.asarray(self._f["gravity"](_vec(q, 5, "q"), self._p), dtype=float).reshape(5)

    def grf(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Force of the ground on the stance foot, world frame, shape (2,) [N].

        From total linear momentum balance, ``grf = m_total (a_com - g_vec)`` with
        ``g_vec = (0, -g)``; ``grf[1] > 0`` when the foot is pressed onto the ground.
        """
        out = self._f["grf"](_vec(q, 5, "q"), _vec(dq, 5, "dq"), _vec(ddq, 5, "ddq"), self._p)
        return np.asarray(out, dtype=float).reshape(2)

    def inverse_dynamics(
        self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Generalized forces and ground reaction force of the pinned model.

        Parameters
        ----------
        q, dq, ddq : array_like, shape (5,)
            Paper coordinates and their first two time derivatives.

        Returns
        -------
        tau : numpy.ndarray, shape (5,)
            ``M(q) ddq + h(q, dq)`` [N m], conjugate to ``q``: ``tau[0] = tau_v`` (the torque
            about +y the ground would have to apply at the stance foot), ``tau[1:] = u``.
        grf : numpy.ndarray, shape (2,)
            ``(F_x, F_z)`` [N], see :meth:`grf`.
        """
        q = _vec(q, 5, "q")
        dq = _vec(dq, 5, "dq")
        ddq = _vec(ddq, 5, "ddq")
        tau = self.mass_matrix(q) @ ddq + self.bias(q, dq)
        return tau, self.grf(q, dq, ddq)

    def inverse_dynamics_batch(
        self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`inverse_dynamics` over time: inputs (N, 5); returns (N, 5) and (N, 2)."""
        q, dq, ddq = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, dq, ddq))
        out = [self.inverse_dynamics(*row) for row in zip(q, dq, ddq, strict=True)]
        return np.array([o[0] for o in out]), np.array([o[1] for o in out])

    def forward_dynamics(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Pinned-model accelerations ``ddq = M^-1 (tau - h)``, shape (5,) [rad/s^2]."""
        return np.linalg.solve(self.mass_matrix(q), _vec(tau, 5, "tau") - self.bias(q, dq))

    def energy(self, q: np.ndarray, dq: np.ndarray) -> tuple[float, float]:
        """Total mechanical energy of the pinned model.

        Returns
        -------
        kinetic, potential : float
            ``sum 1/2 m |v_com|^2 + 1/2 I phi_dot^2`` and ``g sum m z_com`` [J], with z = 0 at
            the stance foot.
        """
        out = self._f["energy"](_vec(q, 5, "q"), _vec(dq, 5, "dq"), self._p)
        kinetic, potential = np.asarray(out, dtype=float).reshape(2)
        return float(kinetic), float(potential)

    def points(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Named point positions (x, z) [m] in the stance frame, each shape (2,).

        Keys are :data:`POINT_NAMES`: stance_foot, stance_knee, hip, head, swing_knee,
        swing_foot.
        """
        pts = np.asarray(self._f["points"](_vec(q, 5, "q"), self._p), dtype=float)
        pts = np.broadcast_to(pts, (2, len(POINT_NAMES)))
        return {name: pts[:, i].copy() for i, name in enumerate(POINT_NAMES)}

    def com(self, q: np.ndarray) -> np.ndarray:
        """Position (x, z) [m] of the total COM in the stance frame, shape (2,)."""
        return np.asarray(self._f["com"](_vec(q, 5, "q"), self._p), dtype=float).reshape(2)

    def com_velocity(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Velocity [m/s] of the total COM, shape (2,)."""
        out = self._f["com_vel"](_vec(q, 5, "q"), _vec(dq, 5, "dq"), self._p)
        return np.asarray(out, dtype=float).reshape(2)

    def com_acceleration(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """Acceleration [m/s^2] of the total COM, shape (2,)."""
        out = self._f["com_acc"](_vec(q, 5, "q"), _vec(dq, 5, "dq"), _vec(ddq, 5, "ddq"), self._p)
        return np.asarray(out, dtype=float).reshape(2)

    # ---- floating-base model (x_foot, z_foot, q1..q5) -------------------------------------

    def mass_matrix7(self, q7: np.ndarray) -> np.ndarray:
        """Floating-base mass matrix ``M_e(q7)``, shape (7, 7)."""
        return np.asarray(self._f["mass7"](_vec(q7, 7, "q7"), self._p), dtype=float)

    def bias7(self, q7: np.ndarray, dq7: np.ndarray) -> np.ndarray:
        """Floating-base bias ``h_e = C_e dq7 + G_e``, shape (7,) (rows 0-1 in N)."""
        out = self._f["bias7"](_vec(q7, 7, "q7"), _vec(dq7, 7, "dq7"), self._p)
        return np.asarray(out, dtype=float).reshape(7)

    def swing_foot_jacobian7(self, q7: np.ndarray) -> np.ndarray:
        """Jacobian of the swing-foot world position w.r.t. ``q7``, shape (2, 7)."""
        out = self._f["jac_swing7"](_vec(q7, 7, "q7"), self._p)
        return np.asarray(out, dtype=float).reshape(2, 7)

    def stance_foot_jacobian7(self, q7: np.ndarray) -> np.ndarray:
        """Jacobian of the stance-foot world position w.r.t. ``q7``, shape (2, 7) (``[I, 0]``)."""
        out = self._f["jac_stance7"](_vec(q7, 7, "q7"), self._p)
        return np.broadcast_to(np.asarray(out, dtype=float), (2, 7)).copy()

    def impact(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inelastic, non-slipping swing-foot impact (no relabelling).

        Solves ``[[M_e, -J^T], [J, 0]] [dq7+; F] = [M_e dq7-; 0]`` with ``J`` the swing-foot
        Jacobian in ``q7 = (x_foot, z_foot, q)``, ``q7 = (0, 0, q)`` and
        ``dq7- = (0, 0, dq)`` (stance foot at rest before impact).

        Parameters
        ----------
        q, dq : array_like, shape (5,)
            Pre-impact paper coordinates and velocities.

        Returns
        -------
        dq_plus_7 : numpy.ndarray, shape (7,)
            Post-impact velocity in the same coordinates (old stance foot frame): entries 0-1
            are the old stance foot's velocity [m/s], entries 2-6 are ``dq+`` [rad/s].
        impulse : numpy.ndarray, shape (2,)
            Impulse [N s] of the ground on the swing foot, world frame (x, z).
        """
        q7 = np.concatenate([[0.0, 0.0], _vec(q, 5, "q")])
        dq7_minus = np.concatenate([[0.0, 0.0], _vec(dq, 5, "dq")])
        mass = self.mass_matrix7(q7)
        jac = self.swing_foot_jacobian7(q7)
        kkt = np.block([[mass, -jac.T], [jac, np.zeros((2, 2))]])
        rhs = np.concatenate([mass @ dq7_minus, np.zeros(2)])
        sol = np.linalg.solve(kkt, rhs)
        return sol[:7], sol[7:]

    def angular_momentum(self, q7: np.ndarray, dq7: np.ndarray, point: np.ndarray) -> float:
        """Angular momentum (y component) about a fixed world point [kg m^2/s].

        ``L = sum_i m_i ((r_i - p) x v_i)_y + I_i dphi_i/dt``, with
        ``(r x v)_y = r_z v_x - r_x v_z``: positive about +y, i.e. in the sense of increasing
        ``phi`` (from +z toward +x), the same sense as a positive segment angular velocity.

        Parameters
        ----------
        q7, dq7 : array_like, shape (7,)
            Floating-base coordinates ``(x_foot, z_foot, q1..q5)`` and their velocities.
        point : array_like, shape (2,)
            The world point ``p = (x, z)`` [m].
        """
        out = self._f["ang_mom"](
            _vec(q7, 7, "q7"), _vec(dq7, 7, "dq7"), _vec(point, 2, "point"), self._p
        )
        return float(out)

    relabel = staticmethod(relabel)
    segment_angles = staticmethod(segment_angles)


@functools.cache
def reference_biped(params: PlanarBipedParams = RABBIT) -> ReferenceBiped:
    """Cached :class:`ReferenceBiped` for ``params`` (the derivation itself is shared)."""
    return ReferenceBiped(params)
