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
  step lasts ``duration`` and (``periodic``) dq(0) = impact(q(T), dq(T)).dq; inequalities: every
  limit of the paper's problem at the samples (exact swing-tibia clearance), the impact rows of
  :mod:`rabbit_pin.periodic`, and sigma bounded away from 0 (the robot keeps moving forward).
* **Derivatives.** This formulation uses finite-difference Jacobians (scipy's 2-point rule) of
  the cost and the constraints; the time-polynomial formulation has analytic ones.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import BFGS, NonlinearConstraint, minimize

from .errors import InvalidArgumentError
from .model.impact import ImpactMap
from .periodic import (
    MIN_IMPULSE,
    MIN_LIFTOFF_SPEED,
    check_periodic_ends,
)
from .problem import ClimbProblem
from .trajectory import basis
from .transcription import TIBIA_POINTS, joint_ranges

#: Degree of the Chebyshev interpolants of g1 I and 1/theta_dot over the step.
CHEBYSHEV_DEGREE = 48
#: Gauss-Legendre nodes (in theta) of the cost integral.
COST_NODES = 32
#: sigma^2 / 2 stays above this fraction of its lift-off value (no stall, no reversal).
MIN_ZETA_FRACTION = 0.05
MAX_ROUNDS = 4


class ExactTranscription:
    """Cost and constraints of a step with virtual constraints and exact zero dynamics."""

    def __init__(self, robot, problem: ClimbProblem) -> None:
        problem.check_boundary(robot)
        self.robot, self.problem = robot, problem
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
        self.M = problem.degree
        self.qa_start, self.qa_end = q0[1:], q1[1:]
        self.size = 4 * (self.M - 1) + 1
        self.weight = robot.total_mass * 9.81
        self.impact = ImpactMap.at(robot, q1, problem.stance) if problem.periodic else None
        self._ranges = joint_ranges(robot, problem)
        x, w = np.polynomial.legendre.leggauss(COST_NODES)
        self.cost_s, self.cost_w = 0.5 * (x + 1.0), 0.5 * w
        self.set_samples(np.linspace(0.0, 1.0, problem.samples))
        self._cache: tuple | None = None

    def set_samples(self, s: np.ndarray) -> None:
        self.samples = np.unique(np.round(np.asarray(s, dtype=float), 12))

    # ---------------------------------------------------------------- the motion
    def alpha(self, x: np.ndarray) -> np.ndarray:
        a = np.empty((4, self.M + 1))
        a[:, 0], a[:, -1] = self.qa_start, self.qa_end
        a[:, 1:-1] = np.asarray(x[:-1], dtype=float).reshape(4, self.M - 1)
        return a

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """q(s) as Bernstein coefficients in s (5, M+1): exact (theta is degree 1 in s)."""
        a = self.alpha(x)
        theta_k = self.theta_plus + self.span * np.arange(self.M + 1) / self.M
        return np.vstack((theta_k + self.w * a[0], a))

    def geometry(self, x: np.ndarray, s: np.ndarray):
        """q, dq/dtheta, d2q/dtheta2 at phases s."""
        b = basis(self.M, self.span, np.asarray(s, dtype=float) * self.span)
        c = self.coefficients(x).T
        return b.b0 @ c, b.b1 @ c, b.b2 @ c

    def _zero_dynamics(self, x: np.ndarray):
        """Chebyshev interpolants of zeta(s) and t(s), and sigma's sign (cached per x)."""
        if self._cache is not None and np.array_equal(self._cache[0], x):
            return self._cache[1]
        robot, stance = self.robot, self.problem.stance
        cheb = np.polynomial.Chebyshev

        def g1_inertia(s):
            q, qp, _ = self.geometry(x, s)
            g1 = robot.inverse_dynamics(q, np.zeros_like(q), np.zeros_like(q), stance).tau_v
            return g1 * self._inertia(q, qp)

        f = cheb.interpolate(g1_inertia, CHEBYSHEV_DEGREE, domain=[0.0, 1.0])
        F = f.integ()
        F = F - F(0.0)
        q0, qp0, _ = self.geometry(x, np.array([0.0]))
        i0 = float(self._inertia(q0, qp0)[0])
        sigma0 = i0 * float(x[-1])
        zeta0 = 0.5 * sigma0**2
        sign = 1.0 if sigma0 >= 0.0 else -1.0

        def zeta(s):
            return zeta0 - self.span * F(s)

        floor = 1e-9 * max(zeta0, 1e-12)

        def inv_rate(s):
            q, qp, _ = self.geometry(x, s)
            sigma = sign * np.sqrt(2.0 * np.maximum(zeta(s), floor))
            return self._inertia(q, qp) / sigma

        r = cheb.interpolate(inv_rate, CHEBYSHEV_DEGREE, domain=[0.0, 1.0])
        R = r.integ()
        R = R - R(0.0)
        out = {"zeta": zeta, "zeta0": zeta0, "sign": sign, "time": lambda s: self.span * R(s)}
        self._cache = (np.array(x, dtype=float, copy=True), out)
        return out

    def _inertia(self, q: np.ndarray, qp: np.ndarray) -> np.ndarray:
        """I = M[0, :] dq/dtheta (sigma = I theta_dot)."""
        from .model.dynamics import mass_matrix

        M = mass_matrix(self.robot, q, self.problem.stance)
        return np.einsum("ni,ni->n", M[:, 0, :], qp)

    def state(self, x: np.ndarray, s: np.ndarray):
        """t, q, dq, ddq, zeta at phases s (tau_v = 0 by construction)."""
        s = np.asarray(s, dtype=float)
        zd = self._zero_dynamics(x)
        q, qp, qpp = self.geometry(x, s)
        inertia = self._inertia(q, qp)
        zeta = zd["zeta"](s)
        sigma = zd["sign"] * np.sqrt(2.0 * np.maximum(zeta, 0.0))
        rate = sigma / inertia
        dq = qp * rate[:, None]
        # the unactuated row is affine in theta_ddot: tau_v = tau_v0 + I theta_ddot = 0
        tv0 = self.robot.inverse_dynamics(q, dq, qpp * rate[:, None] ** 2, self.problem.stance)
        acc = -tv0.tau_v / inertia
        ddq = qpp * rate[:, None] ** 2 + qp * acc[:, None]
        return zd["time"](s), q, dq, ddq, zeta

    # ---------------------------------------------------------------- optimizer's functions
    def cost(self, x: np.ndarray) -> float:
        t, q, dq, ddq, _ = self.state(x, self.cost_s)
        u = self.robot.inverse_dynamics(q, dq, ddq, self.problem.stance).u
        rate = dq @ self.c  # theta_dot
        return float(self.span * np.sum(self.cost_w * np.sum(u**2, axis=1) / rate))

    def equalities(self, x: np.ndarray) -> np.ndarray:
        """T - duration [s], and (periodic) dq(0) - impact(q(T), dq(T)).dq [rad/s]."""
        t, q, dq, _, _ = self.state(x, np.array([0.0, 1.0]))
        out = [np.array([t[1] - self.problem.duration])]
        if self.impact is not None:
            out.append(dq[0] - self.impact.L @ dq[1])
        return np.concatenate(out)

    def inequalities(self, x: np.ndarray, s: np.ndarray | None = None) -> tuple:
        """Rows c <= 0 (normalized) at phases s, and their kinds."""
        p, lim = self.problem, self.problem.limits
        s = self.samples if s is None else np.asarray(s)
        t, q, dq, ddq, zeta = self.state(x, s)
        idd = self.robot.inverse_dynamics(q, dq, ddq, p.stance)
        u, fx, fz = idd.u, idd.grf[:, 0], idd.grf[:, 1]
        W, U, V = self.weight, lim.torque, lim.speed
        rows, kinds = [], []

        def add(kind, val):
            val = np.atleast_2d(np.asarray(val, dtype=float).T).T.reshape(len(s), -1)
            rows.append(val)
            kinds.append(np.full(val.shape, kind))

        add("torque", np.hstack(((u - U) / U, (-u - U) / U)))
        add("friction", np.column_stack(((fx - lim.mu * fz) / W, (-fx - lim.mu * fz) / W)))
        add("normal", (lim.normal_force - fz) / W)
        add("speed", np.hstack(((dq - V) / V, (-dq - V) / V)))
        for row, off, lo, hi, _ in self._ranges:
            val = q @ row + off
            add("joint_range", np.column_stack(((val - hi) / (hi - lo), (lo - val) / (hi - lo))))
        zd = self._zero_dynamics(x)
        add("momentum", (MIN_ZETA_FRACTION * zd["zeta0"] - zeta) / max(zd["zeta0"], 1e-9))
        t_end, _, dq_end, _, _ = self.state(x, np.array([1.0]))  # touch-down
        T = max(float(t_end[0]), 1e-9)
        interior = (s > 0.0) & (s < 1.0)
        if lim.clearance > 0.0:
            pts = self.robot.points(q, p.stance)
            foot, knee = pts["swing_foot"], pts["swing_knee"]
            ramp = lim.clearance_ramp * T
            need = lim.clearance * np.clip(np.minimum(t, T - t) / ramp, 0.0, 1.0)
            d = [p.stairs.box_distances(foot + f * (knee - foot))[0] for f in TIBIA_POINTS]
            if len(p.stairs.nosings()[0]):
                d.append(p.stairs.nosing_distances(foot, knee)[0])
            dist = np.min(np.hstack(d), axis=1)
            val = (need - dist) / lim.clearance
            val[~interior] = -1.0
            add("clearance", val)
        values = np.hstack(rows).ravel()
        kind = np.hstack(kinds).ravel()
        if self.impact is not None:
            F = self.impact.K @ dq_end[0]
            lift = (self.impact.V @ dq_end[0])[1]
            m = self.robot.total_mass
            imp = np.array(
                (
                    (MIN_IMPULSE - F[1]) / m,
                    (F[0] - lim.mu * F[1]) / m,
                    (-F[0] - lim.mu * F[1]) / m,
                    MIN_LIFTOFF_SPEED - lift,
                )
            )
            values = np.concatenate((values, imp))
            kind = np.concatenate((kind, ["impact"] * 3 + ["liftoff"]))
        return values, kind


# ------------------------------------------------------------------------------ solve
def fit_initial(tr: ExactTranscription, t, q, dq) -> np.ndarray:
    """x from a sampled motion (e.g. a time-polynomial solution of the same step): least
    squares of the Bezier coefficients against q2..q5 over its phase, theta_dot(0) from dq."""
    theta = q @ tr.c
    s = (theta - tr.theta_plus) / tr.span
    keep = (s >= -1e-9) & (s <= 1 + 1e-9)
    if not np.all(np.diff(s[keep]) > 0):
        raise InvalidArgumentError("the initial motion's phase theta does not increase")
    b = basis(tr.M, 1.0, np.clip(s[keep], 0.0, 1.0)).b0
    qa = q[keep, 1:]
    rhs = qa - b[:, :1] * tr.qa_start - b[:, -1:] * tr.qa_end
    inner = np.linalg.lstsq(b[:, 1:-1], rhs, rcond=None)[0]  # (M-1, 4)
    return np.concatenate((inner.T.ravel(), [float(dq[0] @ tr.c)]))


def solve_exact(
    problem: ClimbProblem,
    robot,
    solver: str = "SLSQP",
    maxiter: int = 500,
    initial=None,
    progress=None,
):
    """Solve a step with exact zero dynamics; returns a :class:`~rabbit_pin.solve.Solution`.

    ``initial``: x, or None to start from the time-polynomial solution of the same step
    (periodic if ``problem.periodic``, |tau_v| <= 1 at the samples), fitted to the phase.
    """
    from .solve import Solution, metrics, solve, verdict

    if problem.periodic:
        check_periodic_ends(robot, problem)
    start = time.perf_counter()
    tr = ExactTranscription(robot, problem)
    if initial is None:
        seed = solve(problem.with_(zero_dynamics="bound"), robot, solver="SLSQP")
        x = fit_initial(tr, seed.t, seed.q, seed.dq)
        seed_info = {"seed_cost": seed.cost, "seed_success": seed.success}
    else:
        x, seed_info = np.asarray(initial, dtype=float), {}
    guess_time = time.perf_counter() - start
    dense = np.linspace(0.0, 1.0, (problem.samples - 1) * problem.dense_factor + 1)
    rounds, it_total, nfev = [], 0, 0
    status, message, converged = -1, "not started", False
    for rnd in range(MAX_ROUNDS):
        res, converged = _solve_round(tr, x, solver, maxiter, rnd, progress)
        x = res.x
        it_total += int(getattr(res, "nit", 0) or getattr(res, "niter", 0))
        nfev += int(res.nfev)
        status, message = int(res.status), str(res.message)
        bad = _violated_phases(tr, x, dense)
        rounds.append(
            {
                "round": rnd,
                "iterations": int(getattr(res, "nit", 0)),
                "status": status,
                "message": message,
                "samples": len(tr.samples),
                "added": len(bad),
            }
        )
        if not converged or not len(bad):
            break
        tr.set_samples(np.concatenate((tr.samples, bad)))
    t, q, dq, ddq, _ = tr.state(x, dense)
    idd = robot.inverse_dynamics(q, dq, ddq, problem.stance)
    met = metrics(robot, problem, t, q, dq, ddq)
    met["cost_quadrature"] = tr.cost(x)
    met["duration_error"] = float(tr.equalities(x)[0])
    feasible = met["max_violation"] <= 1e-6 and abs(met["duration_error"]) <= 1e-6
    msg = verdict(converged, feasible, status, message, met)
    return Solution(
        success=bool(converged and feasible),
        status=status,
        message=msg,
        iterations=it_total,
        evaluations={"nfev": nfev, "njev": 0},
        wall_time=time.perf_counter() - start,
        cost=met["cost_quadrature"],
        metrics=met,
        problem=problem,
        solver={
            "method": solver,
            "derivatives": "fd (2-point)",
            "formulation": "virtual constraints in theta = c.q, exact zero dynamics",
            "phase": {
                "c": tr.c.tolist(),
                "theta_plus": tr.theta_plus,
                "theta_minus": tr.theta_minus,
                "theta_dot_plus": float(x[-1]),
            },
            "initial_guess_time": guess_time,
            "rounds": rounds,
            "quadrature": f"Gauss-Legendre in theta, {COST_NODES} nodes; Chebyshev degree "
            f"{CHEBYSHEV_DEGREE} for the zero dynamics",
            **seed_info,
        },
        coefficients=tr.coefficients(x),
        t=t,
        q=q,
        dq=dq,
        ddq=ddq,
        u=idd.u,
        tau_v=idd.tau_v,
        grf=idd.grf,
        robot=robot.model.name,
        basis="bernstein in s = (theta - theta+) / (theta- - theta+), shape (5, degree+1)",
    )


def _solve_round(tr, x, solver, maxiter, rnd, progress):
    """One optimizer run on the current samples (finite-difference Jacobians)."""
    scale = max(tr.cost(x), 1.0)
    counts = {"n": 0}

    def fun(z):
        counts["n"] += 1
        return tr.cost(z) / scale

    def callback(z, *_):
        if progress is not None:
            progress(
                {
                    "round": rnd,
                    "iteration": counts["n"],
                    "cost": tr.cost(z),
                    "violation": float(max(0.0, tr.inequalities(z)[0].max())),
                }
            )

    if solver == "SLSQP":
        cons = [
            {"type": "eq", "fun": tr.equalities},
            {"type": "ineq", "fun": lambda z: -tr.inequalities(z)[0]},
        ]
        res = minimize(
            fun,
            x,
            method="SLSQP",
            constraints=cons,
            callback=callback,
            options={"maxiter": maxiter, "ftol": 1e-10},
        )
        return res, bool(res.success)
    nl = [
        NonlinearConstraint(tr.equalities, 0.0, 0.0, jac="2-point", hess=BFGS()),
        NonlinearConstraint(
            lambda z: tr.inequalities(z)[0], -np.inf, 0.0, jac="2-point", hess=BFGS()
        ),
    ]
    res = minimize(
        fun,
        x,
        method="trust-constr",
        jac="2-point",
        hess=BFGS(),
        constraints=nl,
        callback=callback,
        options={"maxiter": maxiter, "gtol": 1e-6, "xtol": 1e-10},
    )
    return res, res.status in (1, 2)


def _violated_phases(tr: ExactTranscription, x: np.ndarray, dense: np.ndarray) -> np.ndarray:
    vals, _ = tr.inequalities(x, dense)
    n_imp = 4 if tr.impact is not None else 0
    per = vals[: len(vals) - n_imp].reshape(len(dense), -1)
    bad = dense[np.any(per > 1e-7, axis=1)]
    return np.setdiff1d(bad, tr.samples)
