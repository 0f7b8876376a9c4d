"""One optimizer run of a round, for each solver of the registry :data:`SOLVERS`.

The driver (:mod:`rabbit_pin.solver.driver`) decides which path rows a round carries and how far
inside their limits (:class:`RoundSetup`); this module turns that and the formulation's own
step rows into scipy's constraint objects and runs ``scipy.optimize.minimize``:

* nonlinear path rows  c(x) <= -margin  (the masked rows of the limit table);
* linear path rows  G x <= h  (speed and joint ranges of an affine formulation);
* the formulation's linear equalities and inequalities (a periodic time polynomial);
* its nonlinear equalities (collocation, the phase's duration and periodicity) and
  inequalities (the phase's impact rows).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import BFGS, LinearConstraint, NonlinearConstraint, minimize

from ..formulations.base import Formulation, RowCache
from .sqp import formulation_model, scaling, trust_region_sqp

#: trust-constr: optimality, trust radius and barrier tolerances.
GTOL, XTOL, BARRIER_TOL = 1e-3, 1e-7, 1e-7
#: SLSQP's stopping tolerance on the change of the scaled cost J / J(start).
SLSQP_FTOL = 1e-8
#: trust-constr as a certifier, from a point already feasible on the dense grid (the
#: multi-start's best). Left to itself, scipy starts every slack at max(-1.5 c, 1), a whole
#: normalized unit from an active row, which walks the iterate away from the optimum it was
#: given (the default climb: to J = 495-511 in 971-3000 iterations; with the rows x 1000 and
#: a tiny barrier and radius, 37-73 iterations, and no certificate at all for many sweep
#: points). With ``interior`` every inequality row is kept strictly feasible (scipy's
#: ``keep_feasible``: each slack is the row's true distance to its bound, Nocedal & Wright's
#: technique), its bound raised to the start's value where the start is on or over it, plus
#: ``interior`` (normalized): the start is interior, and no row can end more violated than
#: it started. trust-constr then converges where it starts: the default climb in 10
#: iterations, the periodic step, which failed before, in 10 (measured 2026-12-17).
CERTIFY = {
    "row_scale": 1000.0,
    "gtol": 1e-6,
    "initial_barrier_parameter": 1e-6,
    "initial_tr_radius": 1e-3,
    "maxiter": 300,
    "interior": 1e-10,
}
#: The second attempt: a larger barrier and radius, which certify the periodic step where the
#: first stalls (measured: 458 iterations to J = 6126.40 from SLSQP's 6123.72).
CERTIFY_FALLBACK = {
    **CERTIFY,
    "initial_barrier_parameter": 1e-4,
    "initial_tr_radius": 1e-2,
    "maxiter": 1000,
}
CERTIFY_ATTEMPTS = (CERTIFY, CERTIFY_FALLBACK)
VERBOSE = 0


@dataclass
class RoundSetup:
    """What one round hands the optimizer.

    Attributes
    ----------
    form : Formulation
    x : (nx,) array, the start
    solver : a key of :data:`SOLVERS`
    fd : bool
        scipy's finite differences instead of the analytic derivatives.
    maxiter : int
    mask : (R,) bool array over ``form.path_rows``: the rows this round carries
    margin : (r,) array: the carried rows are enforced as c <= -margin
    G, h : the carried linear path rows, G x <= h
    cost_unit : float
        The optimizer sees J / cost_unit (1 for RABBIT).
    record : callable(x, violation, cost=None)
        Called once per iteration.
    options : dict, optional
        trust-constr options overriding the defaults, and ``row_scale`` (see :data:`CERTIFY`).
    """

    form: Formulation
    x: np.ndarray
    solver: str
    fd: bool
    maxiter: int
    mask: np.ndarray
    margin: np.ndarray
    G: np.ndarray
    h: np.ndarray
    cost_unit: float
    record: Callable
    options: dict | None = None


def hessian_name(solver: str, derivatives: str) -> str:
    if solver == "SLSQP":
        return "SLSQP's own BFGS"
    if solver == "sqp":
        return "Gauss-Newton (cost), then damped BFGS of the Lagrangian"
    if derivatives == "fd":
        return "BFGS (cost and constraints)"
    return "Gauss-Newton (cost), constraint curvature omitted"


def _zero_hessian(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Constraint curvature left out: Gauss-Newton cost model with linearized constraints."""
    return np.zeros((len(x), len(x)))


class _Functions:
    """The cost, its derivatives and the carried path rows, counted and cached."""

    def __init__(self, s: RoundSetup) -> None:
        self.s, self.form = s, s.form
        self.cache = RowCache(s.form, s.mask)
        self.nfev = self.njev = 0

    def fun(self, x):
        self.nfev += 1
        return self.form.cost(x) / self.s.cost_unit

    def grad(self, x):
        self.njev += 1
        return self.form.cost(x, gradient=True)[1] / self.s.cost_unit

    def hess(self, x):
        return self.form.cost_gauss_newton(x) / self.s.cost_unit

    def cons(self, x):
        return self.cache.get(x).values

    def cons_jac(self, x):
        return self.cache.get(x).jacobian


def _upper(bound, start: Callable, slack: float | None):
    """A row block's upper bound; with ``slack`` (trust-constr kept strictly feasible, see
    :data:`CERTIFY`) raised to the start's value where the start is on or over it, plus slack,
    so that the start is interior and no row ends up more violated than it started."""
    if slack is None:
        return bound
    return np.maximum(bound, start()) + slack


def _trust_constr_rows(s: RoundSetup, f: _Functions, K: float, slack: float | None) -> list:
    """trust-constr's constraint objects: the inequality rows multiplied by K, and, with
    ``slack``, kept strictly feasible (see :data:`CERTIFY`)."""
    form, fd = s.form, s.fd
    constraints = []
    if s.mask.any():
        constraints.append(
            NonlinearConstraint(
                (lambda x: K * f.cons(x)) if K != 1.0 else f.cons,
                -np.inf,
                K * _upper(-s.margin, lambda: f.cons(s.x), slack),
                jac="2-point"
                if fd
                else ((lambda x: K * f.cons_jac(x)) if K != 1.0 else f.cons_jac),
                hess=BFGS() if fd else _zero_hessian,
                keep_feasible=slack is not None,
            )
        )
    if len(s.G):
        constraints.append(
            LinearConstraint(
                K * s.G,
                -np.inf,
                K * _upper(s.h, lambda: s.G @ s.x, slack),
                keep_feasible=slack is not None,
            )
        )
    if (eq := form.linear_equalities()) is not None:
        constraints.append(LinearConstraint(eq[0], eq[1], eq[1]))
    if (ineq := form.linear_inequalities()) is not None:
        Gp, hp = ineq
        constraints.append(
            LinearConstraint(
                K * Gp,
                -np.inf,
                K * _upper(hp, lambda: Gp @ s.x, slack),
                keep_feasible=slack is not None,
            )
        )
    if form.has_equalities():
        constraints.append(
            NonlinearConstraint(
                lambda x: form.equalities(x, jac=False)[0],
                0.0,
                0.0,
                jac="2-point" if fd else (lambda x: form.equalities(x)[1]),
                hess=BFGS(),
            )
        )
    if form.has_inequalities():
        ub = _upper(0.0, lambda: form.inequalities(s.x, jac=False)[0], slack)
        constraints.append(
            NonlinearConstraint(
                lambda x: K * form.inequalities(x, jac=False)[0],
                -np.inf,
                K * ub,
                jac="2-point" if fd else (lambda x: K * form.inequalities(x)[1]),
                hess=BFGS(),
                keep_feasible=slack is not None,
            )
        )

    return constraints


#: trust-constr factorizes its KKT system densely (QR) up to this many inequality rows and with
#: a sparse LU above: counted in instructions (valgrind) on the default climb's certificate,
#: 243 rows, dense costs 0.19 G less; on the walk's, 331 rows, 0.1 G more.
DENSE_KKT_ROWS = 280


def _rows(s: RoundSetup) -> int:
    """The inequality rows a round carries: its path rows and its linear rows."""
    return int(np.count_nonzero(s.mask)) + len(s.G)


def _trust_constr(s: RoundSetup, f: _Functions):
    options = {"gtol": GTOL, "xtol": XTOL, "barrier_tol": BARRIER_TOL, **(s.options or {})}
    K = options.pop("row_scale", 1.0)
    slack = options.pop("interior", None)
    options.pop("maxiter", None)
    fd = s.fd
    constraints = _trust_constr_rows(s, f, K, slack)

    def callback(intermediate_result):
        r = intermediate_result
        s.record(r.x, float(r.constr_violation) / K, r.fun * s.cost_unit)

    result = minimize(
        f.fun,
        s.x,
        method="trust-constr",
        jac="2-point" if fd else f.grad,
        hess=BFGS() if fd else f.hess,
        constraints=constraints,
        callback=callback,
        options={
            "maxiter": s.maxiter,
            "verbose": VERBOSE,
            # Sparse constraint Jacobians make trust-constr factorize its KKT system with a
            # sparse LU (the slack block is diagonal) instead of a dense QR of the
            # rows x (variables + slacks) matrix, which grows as rows^3: above
            # DENSE_KKT_ROWS rows, where the dense QR is the cheaper
            "sparse_jacobian": _rows(s) > DENSE_KKT_ROWS,
            **options,
        },
    )
    return result, result.status in (1, 2)


def _slsqp(s: RoundSetup, f: _Functions):
    form, fd = s.form, s.fd
    constraints = []
    if s.mask.any():
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda x: -f.cons(x) - s.margin,
                **({} if fd else {"jac": lambda x: -f.cons_jac(x)}),
            }
        )
    if len(s.G):
        Gm, hm = s.G, s.h
        constraints.append({"type": "ineq", "fun": lambda x: hm - Gm @ x, "jac": lambda x: -Gm})
    if (eq := form.linear_equalities()) is not None:
        Ae, be = eq
        constraints.append({"type": "eq", "fun": lambda x: Ae @ x - be, "jac": lambda x: Ae})
    if (ineq := form.linear_inequalities()) is not None:
        Gp, hp = ineq
        constraints.append({"type": "ineq", "fun": lambda x: hp - Gp @ x, "jac": lambda x: -Gp})
    if form.has_equalities():
        constraints.append(
            {
                "type": "eq",
                "fun": lambda x: form.equalities(x, False)[0],
                **({} if fd else {"jac": lambda x: form.equalities(x)[1]}),
            }
        )
    if form.has_inequalities():
        constraints.append(
            {
                "type": "ineq",
                "fun": lambda x: -form.inequalities(x, False)[0],
                **({} if fd else {"jac": lambda x: -form.inequalities(x)[1]}),
            }
        )

    # SLSQP is sensitive to scaling: its cost is divided by the start's, so that J and the
    # normalized constraint rows are of order 1 (the reported cost is not scaled), and, for a
    # formulation with ``scaled_rounds``, it works in y = L^T x, L L^T the cost's
    # Gauss-Newton Hessian at the start (its BFGS model then starts from the cost's curvature
    # instead of the identity).
    scale = max(form.cost(s.x), 1.0)
    T = scaling(form, s.x, scale) if form.scaled_rounds else np.eye(len(s.x))

    def callback(yk):
        xk = T @ yk
        viol = float(max(0.0, f.cons(xk).max(initial=0.0)))
        s.record(xk, viol)

    result = minimize(
        lambda y: f.fun(T @ y) / scale,
        np.linalg.solve(T, s.x),
        method="SLSQP",
        jac=None if fd else (lambda y: (f.grad(T @ y) / scale) @ T),
        constraints=[_in_scaled(c, T) for c in constraints],
        callback=callback,
        options={"maxiter": s.maxiter, "ftol": SLSQP_FTOL},
    )
    result.x = T @ result.x
    return result, bool(result.success)


def _in_scaled(con: dict, T: np.ndarray) -> dict:
    """An SLSQP constraint of x as one of y, x = T y."""
    out = {"type": con["type"], "fun": lambda y: con["fun"](T @ y)}
    if "jac" in con:
        out["jac"] = lambda y: con["jac"](T @ y) @ T
    return out


def _sqp(s: RoundSetup, f: _Functions):
    """One round by the trust-region SQP (:mod:`.sqp`) on the round's rows; options: the
    initial ``radius`` (scaled variables) and ``maxiter``."""
    options = dict(s.options or {})
    T, evaluate = formulation_model(s.form, s.x, s.mask, s.G, s.h, margin=s.margin)

    def record(y, model):
        s.record(T @ y, model.worst(), model.f * max(s.form.cost(s.x), 1e-9))

    with np.errstate(all="ignore"):
        result = trust_region_sqp(
            evaluate,
            np.linalg.solve(T, s.x),
            min(s.maxiter, options.get("maxiter", s.maxiter)),
            radius=options.get("radius", 1.0),
            record=record,
        )
    result.x = T @ result.x
    f.nfev, f.njev = result.nfev, result.nfev
    return result, result.status == 0


#: solver name -> one round's optimizer run
SOLVERS = {"trust-constr": _trust_constr, "SLSQP": _slsqp, "sqp": _sqp}
#: The solvers that certify the multi-start's best (SLSQP's) optimum, with their certificate's
#: options (tried in order) and their name in a solution's message.
CERTIFIERS = {
    "trust-constr": (CERTIFY_ATTEMPTS, "trust-constr"),
    "sqp": (({"radius": 1e-2, "maxiter": 100},), "the trust-region SQP"),
}


def run_round(s: RoundSetup):
    """Run the round's optimizer; returns (scipy result, info dict, converged)."""
    f = _Functions(s)
    result, converged = SOLVERS[s.solver](s, f)
    info = {
        "nfev": f.nfev + f.cache.nfev,
        "njev": f.njev,
        "nonlinear_rows": int(s.mask.sum()),
        "linear_rows": int(len(s.G)),
        "grid_times": len(s.form.grid),
        "iterations": int(getattr(result, "nit", 0)),
        "status": int(result.status),
        "message": str(result.message),
    }
    return result, info, converged
