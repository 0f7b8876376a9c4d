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
* **Push margin** (``problem.push`` > 0, ``climb --push-margin DQ1``): the contact and the
  torques kept along the motions after a push of +-push on dq1 at lift-off (:mod:`.push`).
* **Derivatives, analytic.** Every quantity above is a composition of Bernstein sums (linear in
  x), the contact inverse dynamics (Pinocchio's analytic derivatives: g1 = tau_v(q, 0, 0),
  I = tau_v(q, 0, q') - g1, theta_ddot from tau_v(q, dq, q'' theta_dot^2)) and the Chebyshev
  quadratures (fixed linear maps of node values), so d(t, q, dq, ddq)/dx follows by the chain
  rule (:meth:`PhaseFormulation.samples`); everything downstream is the shared limit table.
"""

from __future__ import annotations

import numpy as np

from ..energy import cost_nodes
from ..errors import InvalidArgumentError
from ..limits import Rows
from ..model import Biped, ImpactMap
from ..model.dynamics import mass_matrix
from ..motion import Samples
from ..problem import ClimbProblem
from ..trajectory import basis
from ..transition import check_periodic_ends
from .base import Formulation, merge_grid
from .ends import Ends, free_info
from .phase_steps import PhaseStepRows
from .push import PushMargin
from .zero_dynamics import (
    CHEBYSHEV_DEGREE,
    ZETA_FLOOR,  # noqa: F401 (named here by the tests)
    cheb_integral,
    cheb_nodes,
    sigma_at,
    zeta_at,
)

#: Gauss-Legendre nodes (in theta) of the cost integral.
COST_NODES = 32
#: sigma^2 / 2 stays above this fraction of its lift-off value (no stall, no reversal).
MIN_ZETA_FRACTION = 0.05
PHASE_BASIS = "bernstein in s = (theta - theta+) / (theta- - theta+), shape (5, degree+1)"


class PhaseFormulation(PushMargin, PhaseStepRows, Formulation):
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
        #: theta_dot at lift-off: x[rate], after the free Bezier coefficients
        self.rate = 4 * (self.degree - 1)
        self.size = self.rate + 1
        # free ends (:mod:`.ends`): the postures and the foot offset after theta_dot+; the
        # duration is the zero dynamics' own (free_duration bounds it), not a variable
        self.ends = Ends.of(robot, problem, self.size, timed=False) if problem.free else None
        if self.ends is not None:
            self.size = self.ends.size
            self.fixed_ends = not problem.free_posture
            self.path_kinds = (*self.path_kinds, *(("body",) if problem.free_posture else ()))
            self._coef_map = self._coefficient_map()
        moving = self.ends is not None and problem.free_posture
        self.impact = (
            ImpactMap.at(robot, q1, problem.stance) if problem.periodic and not moving else None
        )
        x, w = np.polynomial.legendre.leggauss(cost_nodes(problem, COST_NODES))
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
        if self.ends is None:
            a[:, 0], a[:, -1] = self.qa_start, self.qa_end
        else:
            a[:, 0], a[:, -1] = self.ends.q_start(x)[1:], self.ends.q_end(x)[1:]
        a[:, 1:-1] = np.asarray(x[: self.rate], dtype=float).reshape(4, self.degree - 1)
        return a

    def phase_range(self, x: np.ndarray) -> tuple[float, float, np.ndarray | None]:
        """(theta+, theta- - theta+, d(theta- - theta+)/dx or None when the ends are fixed)."""
        if self.ends is None or not self.problem.free_posture:
            return self.theta_plus, self.span, None
        q0, qT = self.ends.q_start(x), self.ends.q_end(x)
        return float(self.c @ q0), float(self.c @ (qT - q0)), self.c @ (self.ends.ET - self.ends.E0)

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """q(s) as Bernstein coefficients in s (5, M+1): exact (theta is degree 1 in s)."""
        a = self.alpha(x)
        theta_plus, span, _ = self.phase_range(x)
        theta_k = theta_plus + span * np.arange(self.degree + 1) / self.degree
        return np.vstack((theta_k + self.w * a[0], a))

    def _coefficient_map(self) -> np.ndarray:
        """d coefficients / d x (5, M+1, nx): they are affine in x."""
        c0 = self.coefficients(np.zeros(self.size))
        return np.stack([self.coefficients(e) - c0 for e in np.eye(self.size)], axis=-1)

    def geometry(self, x: np.ndarray, s: np.ndarray):
        """q, dq/dtheta, d2q/dtheta2 at phases s, and their d/dx, (N, 5, nx) (constant when the
        ends are fixed; with a free posture dq/dtheta = dq/ds / span moves with span)."""
        if self.ends is not None:
            return self._free_geometry(x, np.asarray(s, dtype=float))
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

    def _free_geometry(self, x: np.ndarray, s: np.ndarray):
        _, span, dspan = self.phase_range(x)
        b = basis(self.degree, 1.0, s)  # derivatives in s
        c = self.coefficients(x).T
        G = self._coef_map
        q, qp, qpp = b.b0 @ c, (b.b1 @ c) / span, (b.b2 @ c) / span**2
        jq = np.einsum("ji,kix->jkx", b.b0, G)
        jqp = np.einsum("ji,kix->jkx", b.b1, G) / span
        jqpp = np.einsum("ji,kix->jkx", b.b2, G) / span**2
        if dspan is not None:
            jqp = jqp - (qp / span)[:, :, None] * dspan
            jqpp = jqpp - (2.0 * qpp / span)[:, :, None] * dspan
        return (q, qp, qpp), [jq, jqp, jqpp]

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
        sigma0 = i0 * float(x[self.rate])
        zeta0 = 0.5 * sigma0**2
        sign = 1.0 if sigma0 >= 0.0 else -1.0
        Wn = self._integral(self.nodes)
        f = g1 * inertia
        e = np.zeros(self.size)
        e[self.rate] = 1.0
        dzeta0 = sigma0 * (dI[-1] * float(x[self.rate]) + i0 * e)
        df = dg1[:-1] * inertia[:, None] + g1[:, None] * dI[:-1]
        _, span, dspan = self.phase_range(x)
        zeta, dzeta = zeta_at(zeta0, f, Wn, span, dzeta0, df, dspan)
        sigma, dsigma = sigma_at(sign, zeta0, zeta, dzeta0, dzeta)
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
        _, span, dspan = self.phase_range(x)
        t_all = span * (W @ zd["rate"])
        (q, qp, qpp), (jq, jqp, jqpp) = self.geometry(x, s)
        inertia, _, dI, _ = self._inertia(q, qp, jq, jqp, jac)
        zeta, dzeta = zeta_at(
            zd["zeta0"], zd["f"], W[:-1], span, *((zd["dzeta0"], zd["df"], dspan) if jac else ())
        )
        sigma, dsigma = sigma_at(zd["sign"], zd["zeta0"], zeta, zd.get("dzeta0"), dzeta)
        rate = sigma / inertia
        dq = qp * rate[:, None]
        a0 = qpp * rate[:, None] ** 2
        st = self.problem.stance
        tv = self.robot.inverse_dynamics(q, dq, a0, st, derivatives=jac)
        acc = -tv.tau_v / inertia  # the unactuated row: tau_v(q, dq, a0) + I theta_ddot = 0
        ddq = a0 + qp * acc[:, None]
        interior = (s > 0.0) & (s < 1.0)
        T = float(t_all[-1])
        off = self.ends.foot_offset(x) if self._free_offset else None
        if not jac:
            return Samples(s, t_all[:-1], q, dq, ddq, T, interior, foot_offset=off)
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
        dt_all = span * (W @ zd["drate"])
        if dspan is not None:
            dt_all = dt_all + (W @ zd["rate"])[:, None] * dspan
        doff = self.ends.unit(self.ends.offset) if self._free_offset else None
        return Samples(
            s, t_all[:-1], q, dq, ddq, T, interior, jq, jdq, jddq, dt_all[:-1], dt_all[-1],
            off, doff,
        )  # fmt: skip

    @property
    def _free_offset(self) -> bool:
        return self.ends is not None and self.ends.offset is not None

    def quadrature(self, x, jac=False):
        s = self.samples(x, self.cost_s, jac)
        rate = s.dq @ self.c  # theta_dot
        _, span, dspan = self.phase_range(x)
        w = span * self.cost_w / rate
        dw = None
        if jac:
            drate = np.einsum("k,nkx->nx", self.c, s.jdq)
            dw = -(w / rate)[:, None] * drate
            if dspan is not None:
                dw = dw + (self.cost_w / rate)[:, None] * dspan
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
        _, span, dspan = self.phase_range(x)
        zeta, dzeta = zeta_at(
            zd["zeta0"], zd["f"], W, span, *((zd["dzeta0"], zd["df"], dspan) if jac else ())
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

    # ---------------------------------------------------------------- reporting, seeding
    def extra_metrics(self, x):
        if self.problem.free_duration is not None:
            return {}
        return {"duration_error": float(self._ends(x, False).duration - self.problem.duration)}

    def info(self, x):
        theta_plus, span, _ = self.phase_range(x)
        out = {
            "formulation": "virtual constraints in theta = c.q, exact zero dynamics",
            "phase": {
                "c": self.c.tolist(),
                "theta_plus": theta_plus,
                "theta_minus": theta_plus + span if self._moving() else self.theta_minus,
                "theta_dot_plus": float(x[self.rate]),
            },
            "quadrature": f"Gauss-Legendre in theta, {len(self.cost_s)} nodes; Chebyshev degree "
            f"{CHEBYSHEV_DEGREE} for the zero dynamics",
        }
        if self.ends is not None:
            out["free"] = free_info(self.solved_problem(x), self.ends, x)
        return out

    def solved_problem(self, x: np.ndarray) -> ClimbProblem:
        if self.ends is None:
            return self.problem
        p = self.ends.solved_problem(x)
        if self.problem.free_duration is not None:  # the zero dynamics' own T
            p = p.with_(duration=float(self._ends(x, False).duration))
        return p

    def seed_problem(self) -> ClimbProblem:
        """The time-polynomial problem whose solution, fitted to the phase, starts this one."""
        return self.problem.with_(zero_dynamics="bound", push=0.0)  # no push rows there

    def fit(self, t: np.ndarray, q: np.ndarray, dq: np.ndarray, problem=None) -> np.ndarray:
        """x from a sampled motion (e.g. a time-polynomial solution of the same step): least
        squares of the Bezier coefficients against q2..q5 over its phase, theta_dot(0) from dq.
        With free ends, their variables take the motion's postures and ``problem``'s (the
        motion's solved problem) foot offset."""
        tail = self._tail(q[0], q[-1], problem)
        x0 = np.concatenate((np.zeros(self.rate + 1), tail))
        theta_plus, span, _ = self.phase_range(x0)
        a = self.alpha(x0)
        theta = q @ self.c
        s = (theta - theta_plus) / span
        keep = (s >= -1e-9) & (s <= 1 + 1e-9)
        if not np.all(np.diff(s[keep]) > 0):
            raise InvalidArgumentError("the initial motion's phase theta does not increase")
        b = basis(self.degree, 1.0, np.clip(s[keep], 0.0, 1.0)).b0
        qa = q[keep, 1:]
        rhs = qa - b[:, :1] * a[:, 0] - b[:, -1:] * a[:, -1]
        inner = np.linalg.lstsq(b[:, 1:-1], rhs, rcond=None)[0]  # (M-1, 4)
        return np.concatenate((inner.T.ravel(), [float(dq[0] @ self.c)], tail))

    def _tail(self, q0, qT, problem=None) -> np.ndarray:
        """The free ends' variables at postures q0, qT (problem: its offset and T), or none."""
        if self.ends is None:
            return np.zeros(0)
        ends = self.ends if problem is None else Ends.of(self.robot, problem, self.rate + 1, False)
        x = np.concatenate((np.zeros(self.rate + 1), ends.initial()))
        return ends.with_posture(x, np.asarray(q0), np.asarray(qT))[self.rate + 1 :]

    def straight_line(self, theta_dot: float = 1.0) -> np.ndarray:
        """x of the straight-line virtual constraints q_start -> q_end, starting at theta_dot."""
        s = np.arange(1, self.degree) / self.degree
        inner = self.qa_start[:, None] + (self.qa_end - self.qa_start)[:, None] * s
        tail = self._tail(self.problem.q_start, self.problem.q_end)
        return np.concatenate((inner.ravel(), [theta_dot], tail))

    def decision(self, initial: np.ndarray) -> np.ndarray:
        return np.asarray(initial, dtype=float)

    def warm_start(self, solution) -> np.ndarray:
        """x of a neighbouring exact solution: its free Bezier coefficients, theta_dot+ and
        (free ends) its postures and foot offset."""
        from ..errors import InvalidArgumentError

        c = np.asarray(solution.coefficients, dtype=float)
        phase = (solution.solver or {}).get("phase")
        if c.shape != (5, self.degree + 1) or phase is None:
            raise InvalidArgumentError(
                f"initial: a solution with coefficients {c.shape} and phase {phase is not None}; "
                f"expected an exact (virtual-constraint) solution of degree {self.degree}"
            )
        tail = self._tail(solution.problem.q_start, solution.problem.q_end, solution.problem)
        return np.concatenate((c[1:, 1:-1].ravel(), [float(phase["theta_dot_plus"])], tail))
