"""Exact zero dynamics: virtual constraints in a phase variable (hybrid zero dynamics).

The paper's formulation makes every q_k a polynomial in time, so tau_v = 0 can hold only at
points. Here (``ClimbProblem(zero_dynamics="exact")``, ``rabbit-pin climb --exact``) the four
actuated coordinates are Bezier polynomials of a phase variable and the unactuated motion
follows from the dynamics, so tau_v = 0 along the whole step:

* **Phase.** theta = c.q with c = (1, -w, 0, 0, 0), w = l_f / (l_t + l_f): the angle of the line
  from the stance foot to the hip (exact for equal tibia and femur, RABBIT's case; a linear
  approximation otherwise). A shift of theta at fixed q2..q5 rotates the whole robot about the
  foot, so theta is cyclic: its conjugate momentum is the angular momentum sigma about the
  stance foot, and its generalized force is tau_v.
* **Virtual constraints.** (q2..q5) = sum_k alpha_k B_k(s), s = (theta - theta+) / (theta- -
  theta+) in [0, 1], degree ``problem.degree``; alpha_0 and alpha_M are the boundary
  configurations, so q(0) = q_start and q(T) = q_end exactly. q1 = theta + w q2.
* **Zero dynamics, integrated exactly.** With tau_v = 0: d sigma/dt = -g1(q) (the gravity
  torque on q1) and sigma = I(theta) theta_dot, I = M[0, :] dq/dtheta, so
  d(sigma^2/2)/d theta = -g1 I: zeta = sigma^2 / 2 is a quadrature in theta, computed on a
  Chebyshev interpolant of g1 I (``CHEBYSHEV_DEGREE``; its error is tested against a fine
  grid). theta_dot = sigma / I; theta_ddot from the unactuated row of the dynamics; the time
  t(theta) = int dtheta / theta_dot, likewise. tau_v then vanishes to rounding error.
* **Decision vector.** The free Bezier coefficients and theta_dot at lift-off. Equalities: the
  step lasts ``duration`` and (``periodic``) dq(0) = impact(q(T), dq(T)).dq; inequalities: the
  limit table at the samples, the transition rows, and zeta bounded away from 0 (the robot
  keeps moving forward; ``MIN_ZETA_FRACTION``).
* **Push margin** (``problem.push`` > 0, ``climb --push-margin DQ1``). A push of dq1 by p at
  lift-off changes sigma by M[0, 0](q_start) p (q_start is fixed) and, once the controller is
  back on the virtual constraints, the step follows the same zero dynamics from theta_dot+ +
  M[0, 0] p / I(theta+). Rows "push torque", "push friction" and "push normal" keep the
  torque limit and the contact (friction cone, normal-force floor) along both pushed motions,
  p = +push and -push, and "push momentum" keeps them moving forward; their Jacobians add
  d theta_dot+ / dx through I. The forces are affine in zeta at a given theta, so rows at
  +-push hold for every push in between.
* **Derivatives, analytic.** Every quantity above is a composition of Bernstein sums (linear in
  x), the contact inverse dynamics (Pinocchio's analytic derivatives: g1 = tau_v(q, 0, 0),
  I = tau_v(q, 0, q') - g1, theta_ddot from tau_v(q, dq, q'' theta_dot^2)) and the Chebyshev
  quadratures (fixed linear maps of node values), so d(t, q, dq, ddq)/dx follows by the chain
  rule (:meth:`PhaseFormulation.samples`); everything downstream is the shared limit table.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidArgumentError
from ..limits import Rows, path_rows
from ..model import Biped, ImpactMap
from ..model.dynamics import mass_matrix
from ..motion import Dynamics, Samples
from ..problem import ClimbProblem
from ..trajectory import basis
from ..transition import check_periodic_ends, transition_rows
from .base import Formulation, merge_grid

#: Degree of the Chebyshev interpolants of g1 I and 1/theta_dot over the step.
CHEBYSHEV_DEGREE = 48
#: Gauss-Legendre nodes (in theta) of the cost integral.
COST_NODES = 32
#: sigma^2 / 2 stays above this fraction of its lift-off value (no stall, no reversal).
MIN_ZETA_FRACTION = 0.05
#: zeta never enters a square root below this fraction of its lift-off value (keeps every
#: quantity finite when a trial point stalls; the momentum rows report the violation).
ZETA_FLOOR = 1e-9
#: The limits the pushed motions keep (``problem.push``): the contact, and the torques it takes.
PUSH_KINDS = ("torque", "friction", "normal")
PHASE_BASIS = "bernstein in s = (theta - theta+) / (theta- - theta+), shape (5, degree+1)"


def cheb_integral(points: np.ndarray, degree: int = CHEBYSHEV_DEGREE) -> np.ndarray:
    """W (len(points), degree + 1): int_0^s f ds ~= W @ f(nodes) for the Chebyshev interpolant
    of f on [0, 1] through :func:`cheb_nodes`."""
    C = np.polynomial.chebyshev
    order = degree + 1
    xk = C.chebpts1(order)
    values_to_coef = C.chebvander(xk, degree).T
    values_to_coef[0] /= order
    values_to_coef[1:] /= 0.5 * order
    xs = 2.0 * np.asarray(points, dtype=float) - 1.0
    integ = np.column_stack(
        [0.5 * C.chebval(xs, C.chebint(np.eye(order)[j], lbnd=-1.0)) for j in range(order)]
    )
    return integ @ values_to_coef


def cheb_nodes(degree: int = CHEBYSHEV_DEGREE) -> np.ndarray:
    return 0.5 * (np.polynomial.chebyshev.chebpts1(degree + 1) + 1.0)


def _zeta(zeta0, f, W, span, dzeta0=None, df=None):
    """zeta = sigma^2 / 2 at the points of the integral matrix W, and d/dx (with dzeta0)."""
    zeta = zeta0 - span * (W @ f)
    return zeta, (None if dzeta0 is None else dzeta0[None, :] - span * (W @ df))


def _sigma(sign, zeta0, zeta, dzeta0=None, dzeta=None):
    """sigma = sign sqrt(2 zeta), zeta floored at ``ZETA_FLOOR * zeta0``, and d/dx."""
    floor = ZETA_FLOOR * max(zeta0, 1e-12)
    live = zeta > floor
    sigma = sign * np.sqrt(2.0 * np.where(live, zeta, floor))
    if dzeta is None:
        return sigma, None
    dfloor = (ZETA_FLOOR * dzeta0 if zeta0 > 1e-12 else 0.0 * dzeta0)[None, :]
    return sigma, np.where(live[:, None], dzeta, dfloor) / sigma[:, None]


class PhaseFormulation(Formulation):
    """Cost and constraints of a step with virtual constraints and exact zero dynamics."""

    affine_kinds = False
    path_kinds = ("torque", "friction", "normal", "clearance")
    # the rounds start from the fitted seed: scaled, the README's exact step takes 33 SLSQP
    # iterations instead of 77 (same J); the time polynomial's rounds from the least-squares
    # guess are not scaled (scaled, one of them ended in a worse optimum, 499.30 for 495.44)
    scaled_rounds = True
    basis_description = PHASE_BASIS
    end = 1.0

    def __init__(self, robot: Biped, problem: ClimbProblem) -> None:
        super().__init__(robot, problem)
        if problem.periodic:
            check_periodic_ends(robot, problem)
        leg = robot.legs[problem.stance]
        self.w = leg.femur_length / (leg.tibia_length + leg.femur_length)
        self.c = np.array([1.0, -self.w, 0.0, 0.0, 0.0])
        q0, q1 = np.array(problem.q_start), np.array(problem.q_end)
        self.theta_plus, self.theta_minus = float(self.c @ q0), float(self.c @ q1)
        self.span = self.theta_minus - self.theta_plus
        if not self.span > 1e-3:
            raise InvalidArgumentError(
                f"exact zero dynamics: the phase theta = q1 - {self.w:.3f} q2 (foot-to-hip angle) "
                f"goes from {self.theta_plus:.4f} to {self.theta_minus:.4f} rad; expected it to "
                "increase over the step"
            )
        self.degree = problem.degree
        self.qa_start, self.qa_end = q0[1:], q1[1:]
        self.size = 4 * (self.degree - 1) + 1
        self.impact = ImpactMap.at(robot, q1, problem.stance) if problem.periodic else None
        x, w = np.polynomial.legendre.leggauss(COST_NODES)
        self.cost_s, self.cost_w = 0.5 * (x + 1.0), 0.5 * w
        self.nodes = cheb_nodes()
        self._integrals: dict[bytes, np.ndarray] = {}
        self._zd_cache: dict[bytes, dict] = {}  # the nominal and the pushed x (push rows)
        self._ends_cache: tuple | None = None
        self.set_grid(np.linspace(0.0, 1.0, problem.samples))
        #: the change of sigma a push of problem.push on dq1 at lift-off makes [kg m^2 / s]
        self.push_sigma = float(mass_matrix(robot, q0[None], problem.stance)[0, 0, 0]) * float(
            problem.push
        )

    # ---------------------------------------------------------------- grid and geometry
    def set_grid(self, points: np.ndarray) -> None:
        self.grid = merge_grid(points, 1.0)

    @property
    def dense_grid(self) -> np.ndarray:
        p = self.problem
        return np.linspace(0.0, 1.0, (p.samples - 1) * p.dense_factor + 1)

    def alpha(self, x: np.ndarray) -> np.ndarray:
        a = np.empty((4, self.degree + 1))
        a[:, 0], a[:, -1] = self.qa_start, self.qa_end
        a[:, 1:-1] = np.asarray(x[:-1], dtype=float).reshape(4, self.degree - 1)
        return a

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """q(s) as Bernstein coefficients in s (5, M+1): exact (theta is degree 1 in s)."""
        a = self.alpha(x)
        theta_k = self.theta_plus + self.span * np.arange(self.degree + 1) / self.degree
        return np.vstack((theta_k + self.w * a[0], a))

    def geometry(self, x: np.ndarray, s: np.ndarray):
        """q, dq/dtheta, d2q/dtheta2 at phases s, and their (constant) d/dx, (N, 5, nx)."""
        b = basis(self.degree, self.span, np.asarray(s, dtype=float) * self.span)
        c = self.coefficients(x).T
        n, nf = len(b.t), self.degree - 1
        jac = []
        for f in (b.b0, b.b1, b.b2):
            J = np.zeros((n, 5, self.size))
            for r in range(4):
                J[:, 1 + r, r * nf : (r + 1) * nf] = f[:, 1:-1]
            J[:, 0, :nf] = self.w * f[:, 1:-1]
            jac.append(J)
        return (b.b0 @ c, b.b1 @ c, b.b2 @ c), jac

    def _integral(self, s: np.ndarray) -> np.ndarray:
        key = np.asarray(s, dtype=float).tobytes()
        if key not in self._integrals:
            if len(self._integrals) > 16:
                self._integrals.clear()
            self._integrals[key] = cheb_integral(s)
        return self._integrals[key]

    def _inertia(self, q, qp, jq, jqp, jac: bool):
        """I = M[0, :] q' (sigma = I theta_dot), g1 = tau_v(q, 0, 0), and their d/dx."""
        st = self.problem.stance
        n, zero = len(q), np.zeros_like(q)
        # one batch: tau_v(q, 0, 0) for g1, then tau_v(q, 0, q') for I + g1
        both = self.robot.inverse_dynamics(
            np.concatenate((q, q)), np.concatenate((zero, zero)), np.concatenate((zero, qp)),
            st, derivatives=jac,
        )  # fmt: skip
        g1, inertia = both.tau_v[:n], both.tau_v[n:] - both.tau_v[:n]
        if not jac:
            return inertia, g1, None, None
        dg_dq, dm_dq = both.dtau_dq[:n, 0], both.dtau_dq[n:, 0]
        dg1 = np.einsum("nk,nkx->nx", dg_dq, jq)
        dI = np.einsum("nk,nkx->nx", dm_dq - dg_dq, jq) + np.einsum(
            "nk,nkx->nx", both.dtau_da[n:, 0], jqp
        )
        return inertia, g1, dI, dg1

    # ---------------------------------------------------------------- zero dynamics
    def zero_dynamics(self, x: np.ndarray, jac: bool = False) -> dict:
        """Node values of zeta and of dt/ds = span I / sigma, with zeta0 and their d/dx
        (cached per x). The d/dx are computed whatever ``jac`` says: the optimizer asks for
        the path rows' Jacobian at every x it tries, so computing them later cost a second
        evaluation of the same x."""
        key = np.asarray(x, dtype=float).tobytes()
        if (hit := self._zd_cache.get(key)) is not None:
            return hit
        ends = np.concatenate((self.nodes, [0.0]))
        (q, qp, _), (jq, jqp, _) = self.geometry(x, ends)
        inertia, g1, dI, dg1 = self._inertia(q, qp, jq, jqp, True)
        i0, inertia, g1 = inertia[-1], inertia[:-1], g1[:-1]
        sigma0 = i0 * float(x[-1])
        zeta0 = 0.5 * sigma0**2
        sign = 1.0 if sigma0 >= 0.0 else -1.0
        Wn = self._integral(self.nodes)
        f = g1 * inertia
        e = np.zeros(self.size)
        e[-1] = 1.0
        dzeta0 = sigma0 * (dI[-1] * float(x[-1]) + i0 * e)
        df = dg1[:-1] * inertia[:, None] + g1[:, None] * dI[:-1]
        zeta, dzeta = _zeta(zeta0, f, Wn, self.span, dzeta0, df)
        sigma, dsigma = _sigma(sign, zeta0, zeta, dzeta0, dzeta)
        drate = dI[:-1] / sigma[:, None] - (inertia / sigma**2)[:, None] * dsigma
        out = {
            "zeta0": zeta0, "sign": sign, "f": f, "rate": inertia / sigma,
            "dzeta0": dzeta0, "df": df, "drate": drate,
        }  # fmt: skip
        if len(self._zd_cache) > 3:
            self._zd_cache.clear()
        self._zd_cache[key] = out
        return out

    def samples(self, x, points=None, jac=False) -> Samples:
        s = self.grid if points is None else np.asarray(points, dtype=float)
        zd = self.zero_dynamics(x, jac)
        ends = np.concatenate((s, [1.0]))
        W = self._integral(ends)
        t_all = self.span * (W @ zd["rate"])
        (q, qp, qpp), (jq, jqp, jqpp) = self.geometry(x, s)
        inertia, _, dI, _ = self._inertia(q, qp, jq, jqp, jac)
        zeta, dzeta = _zeta(
            zd["zeta0"], zd["f"], W[:-1], self.span, *((zd["dzeta0"], zd["df"]) if jac else ())
        )
        sigma, dsigma = _sigma(zd["sign"], zd["zeta0"], zeta, zd.get("dzeta0"), dzeta)
        rate = sigma / inertia
        dq = qp * rate[:, None]
        a0 = qpp * rate[:, None] ** 2
        st = self.problem.stance
        tv = self.robot.inverse_dynamics(q, dq, a0, st, derivatives=jac)
        acc = -tv.tau_v / inertia  # the unactuated row: tau_v(q, dq, a0) + I theta_ddot = 0
        ddq = a0 + qp * acc[:, None]
        interior = (s > 0.0) & (s < 1.0)
        T = float(t_all[-1])
        if not jac:
            return Samples(s, t_all[:-1], q, dq, ddq, T, interior)
        drate = dsigma / inertia[:, None] - (sigma / inertia**2)[:, None] * dI
        jdq = jqp * rate[:, None, None] + qp[:, :, None] * drate[:, None, :]
        ja0 = (
            jqpp * (rate**2)[:, None, None]
            + qpp[:, :, None] * (2.0 * rate)[:, None, None] * (drate[:, None, :])
        )
        dtv = (
            np.einsum("nk,nkx->nx", tv.dtau_dq[:, 0], jq)
            + np.einsum("nk,nkx->nx", tv.dtau_dv[:, 0], jdq)
            + np.einsum("nk,nkx->nx", tv.dtau_da[:, 0], ja0)
        )
        dacc = -dtv / inertia[:, None] + (tv.tau_v / inertia**2)[:, None] * dI
        jddq = ja0 + jqp * acc[:, None, None] + qp[:, :, None] * dacc[:, None, :]
        dt_all = self.span * (W @ zd["drate"])
        return Samples(
            s, t_all[:-1], q, dq, ddq, T, interior, jq, jdq, jddq, dt_all[:-1], dt_all[-1]
        )

    def quadrature(self, x, jac=False):
        s = self.samples(x, self.cost_s, jac)
        rate = s.dq @ self.c  # theta_dot
        w = self.span * self.cost_w / rate
        dw = None
        if jac:
            drate = np.einsum("k,nkx->nx", self.c, s.jdq)
            dw = -(w / rate)[:, None] * drate
        return s, w, dw

    # ---------------------------------------------------------------- rows of its own
    def extra_path_rows(self, x, s, jac):
        """zeta >= MIN_ZETA_FRACTION zeta0 at the grid points ("momentum"), and the push rows."""
        rows = [self._momentum_rows(x, s.points, jac)]
        if self.push_sigma != 0.0:
            rows += self.push_rows(x, s.points, jac)
        return Rows.concatenate(rows)

    def _momentum_rows(self, x, points, jac, D=None, kind="momentum", slot=20_000):
        """zeta >= MIN_ZETA_FRACTION zeta0 at ``points``; Jacobian times D (x's d/d of an
        outer x) when given."""
        zd = self.zero_dynamics(x, jac)
        W = self._integral(np.concatenate((points, [1.0])))[:-1]
        zeta, dzeta = _zeta(
            zd["zeta0"], zd["f"], W, self.span, *((zd["dzeta0"], zd["df"]) if jac else ())
        )
        z0 = max(zd["zeta0"], 1e-9)
        val = (MIN_ZETA_FRACTION * zd["zeta0"] - zeta) / z0
        J = None
        if jac:
            J = (MIN_ZETA_FRACTION * zd["dzeta0"][None, :] - dzeta) / z0
            if zd["zeta0"] > 1e-9:
                J = J - (val / z0)[:, None] * zd["dzeta0"][None, :]
            J = J if D is None else J @ D
        n = len(val)
        return Rows(val, J, np.full(n, kind), points, np.ones(n), np.full(n, slot))

    def pushed(self, x, sign: float, jac: bool):
        """x of the motion after a push of sign * problem.push on dq1 at lift-off (the module
        docstring), and d x_pushed / d x (or None)."""
        (q, qp, _), (jq, jqp, _) = self.geometry(x, np.array([0.0]))
        inertia, _, dI, _ = self._inertia(q, qp, jq, jqp, jac)
        xp = np.array(x, dtype=float, copy=True)
        xp[-1] += sign * self.push_sigma / inertia[0]
        if not jac:
            return xp, None
        D = np.eye(self.size)
        D[-1] -= sign * self.push_sigma / inertia[0] ** 2 * dI[0]
        return xp, D

    def push_rows(self, x, points, jac) -> list[Rows]:
        """Friction, normal-force and momentum rows along both pushed motions at ``points``."""
        out = []
        for k, sign in enumerate((1.0, -1.0)):
            xp, D = self.pushed(x, sign, jac)
            s = self.samples(xp, points, jac)
            if jac:
                s = Samples(
                    s.points, s.t, s.q, s.dq, s.ddq, s.duration, s.interior,
                    *(a @ D for a in (s.jq, s.jdq, s.jddq, s.dt_dx)), s.dT_dx @ D,
                )  # fmt: skip
            dyn = Dynamics.along(self.robot, self.problem.stance, s, jac)
            r = path_rows(self.robot, self.problem, s, dyn, PUSH_KINDS, jac)
            kind = np.char.add("push ", r.kind.astype(str))
            slot = r.slot + 30_000 + k * 100
            out.append(Rows(r.values, r.jacobian, kind, r.point, r.scale, slot))
            out.append(self._momentum_rows(xp, points, jac, D, "push momentum", 20_001 + k))
        return out

    def _ends(self, x, jac):
        """The motion at lift-off and touch-down, with d/dx (cached per x: the optimizer asks
        for the equalities, the inequalities and their Jacobians at the same point)."""
        hit = self._ends_cache
        if hit is None or not np.array_equal(hit[0], x):
            hit = (np.array(x, dtype=float, copy=True), self.samples(x, np.array([0.0, 1.0]), True))
            self._ends_cache = hit
        return hit[1]

    def has_equalities(self) -> bool:
        return True  # the duration (and the periodicity)

    def has_inequalities(self) -> bool:
        return self.impact is not None

    def equalities(self, x, jac=True):
        """T - duration [s], and (periodic) dq(0) - impact(q(T), dq(T)).dq [rad/s]."""
        e = self._ends(x, jac)
        vals = [np.array([e.duration - self.problem.duration])]
        jacs = [e.dT_dx[None, :]] if jac else []
        if self.impact is not None:
            tr = self._transition(e, jac)
            vals.append(tr.eq_values)
            jacs.append(tr.eq_jacobian)
        return np.concatenate(vals), (np.vstack(jacs) if jac else None)

    def inequalities(self, x, jac=True):
        if self.impact is None:
            return None
        tr = self._transition(self._ends(x, jac), jac)
        return tr.values, (tr.jacobian if jac else None)

    def _transition(self, e: Samples, jac: bool):
        zeros = np.zeros((5, self.size))
        D0, DT = (e.jdq[0], e.jdq[1]) if jac else (zeros, zeros)
        return transition_rows(
            self.impact, self.problem, self.robot.total_mass, e.dq[0], e.dq[1], D0, DT
        )

    # ---------------------------------------------------------------- reporting, seeding
    def extra_metrics(self, x):
        return {"duration_error": float(self._ends(x, False).duration - self.problem.duration)}

    def info(self, x):
        return {
            "formulation": "virtual constraints in theta = c.q, exact zero dynamics",
            "phase": {
                "c": self.c.tolist(),
                "theta_plus": self.theta_plus,
                "theta_minus": self.theta_minus,
                "theta_dot_plus": float(x[-1]),
            },
            "quadrature": f"Gauss-Legendre in theta, {COST_NODES} nodes; Chebyshev degree "
            f"{CHEBYSHEV_DEGREE} for the zero dynamics",
        }

    def seed_problem(self) -> ClimbProblem:
        """The time-polynomial problem whose solution, fitted to the phase, starts this one."""
        return self.problem.with_(zero_dynamics="bound", push=0.0)  # no push rows there

    def fit(self, t: np.ndarray, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """x from a sampled motion (e.g. a time-polynomial solution of the same step): least
        squares of the Bezier coefficients against q2..q5 over its phase, theta_dot(0) from dq."""
        theta = q @ self.c
        s = (theta - self.theta_plus) / self.span
        keep = (s >= -1e-9) & (s <= 1 + 1e-9)
        if not np.all(np.diff(s[keep]) > 0):
            raise InvalidArgumentError("the initial motion's phase theta does not increase")
        b = basis(self.degree, 1.0, np.clip(s[keep], 0.0, 1.0)).b0
        qa = q[keep, 1:]
        rhs = qa - b[:, :1] * self.qa_start - b[:, -1:] * self.qa_end
        inner = np.linalg.lstsq(b[:, 1:-1], rhs, rcond=None)[0]  # (M-1, 4)
        return np.concatenate((inner.T.ravel(), [float(dq[0] @ self.c)]))

    def straight_line(self, theta_dot: float = 1.0) -> np.ndarray:
        """x of the straight-line virtual constraints q_start -> q_end, starting at theta_dot."""
        s = np.arange(1, self.degree) / self.degree
        inner = self.qa_start[:, None] + (self.qa_end - self.qa_start)[:, None] * s
        return np.concatenate((inner.ravel(), [theta_dot]))

    def decision(self, initial: np.ndarray) -> np.ndarray:
        return np.asarray(initial, dtype=float)
