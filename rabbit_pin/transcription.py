"""Cost and constraints of a :class:`~rabbit_pin.problem.ClimbProblem` as functions of z.

z holds the free Bernstein coefficients (:mod:`rabbit_pin.trajectory`); q, dq and ddq at any
time are affine in z, so the chain rule through the contact inverse dynamics' analytic
derivatives gives exact gradients. Every path constraint is a row c(z) <= 0, normalized by its
limit so that rows of different units are comparable:

=============  =============================================  ===============
kind           row                                            scale
=============  =============================================  ===============
torque         +-u_i - U                                      U
friction       +-F_x - mu F_z                                 robot weight
normal         F_min - F_z                                    robot weight
tau_v          +-tau_v - eps        (mode "bound")            1 N m
clearance      c(t) - d_box(p)      p on the swing tibia      clearance margin
clearance      c(t) - d_nosing      signed, tibia segment     clearance margin
speed          +-dq_i - V           (linear in z)             V
joint range    theta_j - upper, lower - theta_j (linear)      joint range
=============  =============================================  ===============

The required clearance c(t) ramps from 0 at lift-off and touch-down (where the foot is on a
tread) to the margin over ``clearance_ramp * T``. The cost is J = int_0^T sum u^2 dt by
Gauss-Legendre quadrature.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import Biped, other_leg
from .problem import ClimbProblem
from .trajectory import Basis, Parametrization, basis

#: Points along the swing tibia (0 = foot, 1 = knee) kept clear of the stairs.
TIBIA_POINTS = (0.0, 0.25, 0.5, 0.75, 1.0)
NONLINEAR_KINDS = ("torque", "friction", "normal", "tau_v", "clearance")
LINEAR_KINDS = ("speed", "joint_range")


@dataclass(frozen=True)
class Rows:
    """Constraint rows c <= 0 at a set of sample times.

    Attributes
    ----------
    values : (R,) array, normalized
    jacobian : (R, nz) array or None
    kind : (R,) array of str
    time : (R,) array [s]
    scale : (R,) array
        Multiply ``values`` by it to get physical units.
    """

    values: np.ndarray
    jacobian: np.ndarray | None
    kind: np.ndarray
    time: np.ndarray
    scale: np.ndarray

    def select(self, mask: np.ndarray) -> Rows:
        return Rows(
            self.values[mask],
            None if self.jacobian is None else self.jacobian[mask],
            self.kind[mask],
            self.time[mask],
            self.scale[mask],
        )


def joint_ranges(
    robot: Biped, problem: ClimbProblem
) -> list[tuple[np.ndarray, float, float, float, str]]:
    """Joint ranges as (row over q, offset, lower, upper, name): lower <= row.q + offset <= upper.

    The URDF range of every hip and knee (theta = A q + theta0), plus ``limits.knee`` on the
    paper's knee flexions q2 and q5 when given.
    """
    m = robot.stance_map(problem.stance)
    st, sw = robot.legs[problem.stance], robot.legs[other_leg(problem.stance)]
    out = []
    for leg in (st, sw):
        for joint, index in ((leg.hip_joint, leg.hip_index), (leg.knee_joint, leg.knee_index)):
            lim = robot.joint_limits[joint]
            out.append((m.A[index - 2], m.theta0[index - 2], lim.lower, lim.upper, joint))
    if problem.limits.knee is not None:
        lo, hi = problem.limits.knee
        for k in (1, 4):
            row = np.zeros(5)
            row[k] = 1.0
            out.append((row, 0.0, lo, hi, f"q{k + 1}"))
    return out


def _dz(dq_: np.ndarray, dv_: np.ndarray, da_: np.ndarray, b: Basis) -> np.ndarray:
    """Chain rule: d X / d z for X(q(t_j), dq(t_j), ddq(t_j)); inputs (N, r, 5) -> (N, r, nz)."""
    f0, f1, f2 = b.b0[:, 1:-1], b.b1[:, 1:-1], b.b2[:, 1:-1]
    out = (
        np.einsum("jrk,ji->jrki", dq_, f0)
        + np.einsum("jrk,ji->jrki", dv_, f1)
        + np.einsum("jrk,ji->jrki", da_, f2)
    )
    return out.reshape(out.shape[0], out.shape[1], -1)


class Transcription:
    """A :class:`ClimbProblem` for one robot: z -> cost, constraint rows and their Jacobians.

    Build it (cheap) to inspect a problem at any z without running the optimizer.
    """

    def __init__(self, robot: Biped, problem: ClimbProblem) -> None:
        problem.check_boundary(robot)
        self.robot, self.problem = robot, problem
        self.param = Parametrization(
            problem.degree, problem.duration, np.array(problem.q_start), np.array(problem.q_end)
        )
        T = problem.duration
        x, w = np.polynomial.legendre.leggauss(problem.quadrature)
        self.quad_basis = basis(problem.degree, T, 0.5 * T * (x + 1.0))
        self.quad_weights = 0.5 * T * w
        xc, _ = np.polynomial.legendre.leggauss(max(problem.collocation_points, 1))
        self.collocation_basis = basis(problem.degree, T, 0.5 * T * (xc + 1.0))
        self.weight = robot.total_mass * 9.81
        self._joint_ranges = joint_ranges(robot, problem)
        self._cost_cache: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.set_times(np.linspace(0.0, T, problem.samples))

    # ---------------------------------------------------------------- sample grid
    def set_times(self, times: np.ndarray) -> None:
        """Path constraints are enforced at these times (sorted, unique)."""
        # rounded, so a dense time equal to a uniform one (up to an ulp) is not a second row
        self.times = np.unique(np.round(np.asarray(times, dtype=float), 12))
        self.grid_basis = basis(self.problem.degree, self.problem.duration, self.times)

    @property
    def dense_times(self) -> np.ndarray:
        p = self.problem
        return np.linspace(0.0, p.duration, (p.samples - 1) * p.dense_factor + 1)

    @property
    def size(self) -> int:
        return self.param.size

    # ---------------------------------------------------------------- evaluation
    def trajectory(self, z: np.ndarray, b: Basis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.param.sample(z, b)

    def cost(self, z: np.ndarray, gradient: bool = False):
        """J = int sum u^2 dt [N^2 m^2 s], and dJ/dz if ``gradient``."""
        if gradient:
            u, du = self._cost_terms(z)
        else:
            q, dq, ddq = self.trajectory(z, self.quad_basis)
            u = self.robot.inverse_dynamics(q, dq, ddq, self.problem.stance).u
        J = float(np.einsum("j,ji->", self.quad_weights, u**2))
        if not gradient:
            return J
        return J, 2.0 * np.einsum("j,ji,jiz->z", self.quad_weights, u, du)

    def cost_gauss_newton(self, z: np.ndarray) -> np.ndarray:
        """Gauss-Newton Hessian of the cost, 2 sum_j w_j (du_j/dz)^T (du_j/dz) (PSD)."""
        du = self._cost_terms(z)[1]
        return 2.0 * np.einsum("j,jiz,jiy->zy", self.quad_weights, du, du)

    def _cost_terms(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """u and du/dz at the quadrature nodes; the last z is cached (the optimizer asks for
        the gradient and the Gauss-Newton Hessian at the same point)."""
        hit = self._cost_cache
        if hit is not None and np.array_equal(hit[0], z):
            return hit[1], hit[2]
        q, dq, ddq = self.trajectory(z, self.quad_basis)
        idd = self.robot.inverse_dynamics(q, dq, ddq, self.problem.stance, derivatives=True)
        du = _dz(idd.dtau_dq[:, 1:], idd.dtau_dv[:, 1:], idd.dtau_da[:, 1:], self.quad_basis)
        self._cost_cache = (np.array(z, dtype=float, copy=True), idd.u, du)
        return idd.u, du

    def required_clearance(self, t: np.ndarray) -> np.ndarray:
        lim, T = self.problem.limits, self.problem.duration
        ramp = lim.clearance_ramp * T
        return lim.clearance * np.clip(np.minimum(t, T - t) / ramp, 0.0, 1.0)

    def nonlinear_rows(self, z: np.ndarray, times: np.ndarray | None = None, jac: bool = True):
        """All nonlinear rows at ``times`` (default: the optimizer's grid)."""
        p, lim = self.problem, self.problem.limits
        b = self.grid_basis if times is None else basis(p.degree, p.duration, times)
        t = b.t
        n = len(t)
        q, dq, ddq = self.trajectory(z, b)
        idd = self.robot.inverse_dynamics(q, dq, ddq, p.stance, derivatives=jac)
        vals, jacs, kinds, scales = [], [], [], []

        def add(kind, value, scale, d=None):
            vals.append(value)
            kinds.append(np.full(value.shape, kind))
            scales.append(np.broadcast_to(scale, value.shape))
            if jac:
                jacs.append(d)

        W = self.weight
        if jac:
            dtau = _dz(idd.dtau_dq, idd.dtau_dv, idd.dtau_da, b)
            dgrf = _dz(idd.dgrf_dq, idd.dgrf_dv, idd.dgrf_da, b)
        u, fx, fz = idd.u, idd.grf[:, 0], idd.grf[:, 1]
        U = lim.torque
        for sign in (1.0, -1.0):
            add("torque", (sign * u - U) / U, U, sign * dtau[:, 1:] / U if jac else None)
        for sign in (1.0, -1.0):
            val = (sign * fx - lim.mu * fz) / W
            add(
                "friction",
                val[:, None],
                W,
                (sign * dgrf[:, :1] - lim.mu * dgrf[:, 1:2]) / W if jac else None,
            )
        add("normal", ((lim.normal_force - fz) / W)[:, None], W, -dgrf[:, 1:2] / W if jac else None)
        if p.zero_dynamics == "bound":
            for sign in (1.0, -1.0):
                add(
                    "tau_v",
                    (sign * idd.tau_v - lim.tau_v)[:, None],
                    1.0,
                    sign * dtau[:, :1] if jac else None,
                )
        # clearance of points on the swing tibia, box by box
        interior = (t > 0.0) & (t < p.duration)
        if lim.clearance > 0.0 and np.any(interior):
            foot = self.robot.point_kinematics("swing_foot", q, None, p.stance)
            knee = self.robot.point_kinematics("swing_knee", q, None, p.stance)
            need = self.required_clearance(t)
            m = lim.clearance
            for f in TIBIA_POINTS:
                pos = foot.position + f * (knee.position - foot.position)
                d, g = p.stairs.box_distances(pos)  # (n, 3), (n, 3, 2)
                val = (need[:, None] - d) / m
                val[~interior] = -1.0  # inactive at lift-off and touch-down
                dd = None
                if jac:
                    jp = foot.jacobian + f * (knee.jacobian - foot.jacobian)  # (n, 2, 5)
                    dq_ = -np.einsum("nbi,nik->nbk", g, jp) / m
                    dd = _dz(dq_, np.zeros_like(dq_), np.zeros_like(dq_), b)
                    dd[~interior] = 0.0
                add("clearance", val, m, dd)
            # the nosings against the whole tibia segment (points alone can straddle an edge)
            if len(p.stairs.nosings()[0]):
                d, da, db = p.stairs.nosing_distances(foot.position, knee.position)
                val = (need[:, None] - d) / m
                val[~interior] = -1.0
                dd = None
                if jac:
                    dq_ = (
                        -(
                            np.einsum("nci,nik->nck", da, foot.jacobian)
                            + np.einsum("nci,nik->nck", db, knee.jacobian)
                        )
                        / m
                    )
                    dd = _dz(dq_, np.zeros_like(dq_), np.zeros_like(dq_), b)
                    dd[~interior] = 0.0
                add("clearance", val, m, dd)
        values = np.concatenate(vals, axis=1).ravel()
        kind = np.concatenate(kinds, axis=1).ravel()
        scale = np.concatenate(scales, axis=1).ravel()
        time = np.repeat(t, len(values) // n)
        J = np.concatenate(jacs, axis=1).reshape(len(values), -1) if jac else None
        return Rows(values, J, kind, time, scale)

    def collocation_rows(self, z: np.ndarray, jac: bool = True):
        """tau_v at the collocation points (equalities, mode "collocation")."""
        b = self.collocation_basis
        q, dq, ddq = self.trajectory(z, b)
        idd = self.robot.inverse_dynamics(q, dq, ddq, self.problem.stance, derivatives=jac)
        J = _dz(idd.dtau_dq, idd.dtau_dv, idd.dtau_da, b)[:, 0] if jac else None
        return idd.tau_v, J

    def linear_rows(self, times: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, Rows]:
        """Speed and joint-range rows as  G z <= h  (normalized), plus their description."""
        p, lim = self.problem, self.problem.limits
        b = self.grid_basis if times is None else basis(p.degree, p.duration, times)
        n = len(b.t)
        nf = p.degree - 1
        c = self.param.coefficients(np.zeros(self.size))  # ends only
        G, h, kinds, scales, tt = [], [], [], [], []
        V = lim.speed
        for k in range(5):
            for sign in (1.0, -1.0):
                row = np.zeros((n, 5, nf))
                row[:, k, :] = sign * b.b1[:, 1:-1] / V
                const = sign * (b.b1 @ c[k]) / V
                G.append(row.reshape(n, -1))
                h.append(1.0 - const)
                kinds.append(["speed"] * n)
                scales.append([V] * n)
                tt.append(b.t)
        for row_q, off, lo, hi, _name in self._joint_ranges:
            width = hi - lo
            blk = np.einsum("k,ji->jki", row_q, b.b0[:, 1:-1]).reshape(n, -1)
            const = (b.b0 @ c.T) @ row_q + off
            G += [blk / width, -blk / width]
            h += [(hi - const) / width, (const - lo) / width]
            kinds += [["joint_range"] * n] * 2
            scales += [[width] * n] * 2
            tt += [b.t, b.t]
        G = np.concatenate(G)
        h = np.concatenate(h)
        info = Rows(
            np.zeros(len(h)),
            None,
            np.concatenate(kinds),
            np.concatenate(tt),
            np.concatenate(scales),
        )
        return G, h, info

    def linear_values(self, z: np.ndarray, times: np.ndarray | None = None) -> Rows:
        G, h, info = self.linear_rows(times)
        return Rows(G @ z - h, G, info.kind, info.time, info.scale)
