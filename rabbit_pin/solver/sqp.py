"""A trust-region SQP on a compiled QP solver (DAQP), for a formulation's rows.

Each iteration solves, in the scaled variables y (x = T y, T from the cost's Gauss-Newton
Hessian at the start, as for SLSQP), the quadratic program

    min_p  g.p + p.H p / 2     s.t.  c + C p <= 0,   e + E p = 0,   |p|_inf <= radius

with g, H the cost's gradient and Gauss-Newton Hessian (scaled by the start's cost) and c, C, e,
E the carried rows and their Jacobians (path rows of a working set, linear rows, the
formulation's step rows). The step is accepted on the l1 merit f + nu (sum max(c, 0) + sum |e|)
by the ratio of its actual to its predicted reduction; the radius grows after good steps at the
boundary and shrinks after poor ones (Nocedal & Wright, ch. 18.5). When the linearization
within the radius has no solution, the inequality rows become DAQP's soft constraints (the QP
then minimizes their violation). nu follows the QP's multipliers. It stops when the step and the
predicted reduction are negligible and every carried row is within ``tol``; the multipliers of
its last QP are the rows' KKT multipliers (:func:`kkt_residual` measures first-order
optimality with them).

DAQP (Arnström, Bemporad & Axehill 2022) is a dual active-set solver: warm-started from the
previous iterate's active set it takes a few pivots per QP, which is what makes a re-solve from a
neighbouring optimum cheap.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: DAQP's constraint senses.
INEQUALITY, ACTIVE, EQUALITY, SOFT = 0, 1, 5, 8
#: Trust-region parameters: initial radius (scaled variables), its bounds, the ratio thresholds.
RADIUS, MIN_RADIUS, MAX_RADIUS = 1.0, 1e-10, 1e3
ACCEPT, GOOD, POOR = 1e-4, 0.75, 0.25
#: The QP's Hessian keeps its eigenvalues above this fraction of its largest.
EIGEN_FLOOR = 1e-8
#: DAQP's primal feasibility tolerance (its default, 1e-6, lets the step leave a trust region
#: smaller than that: at a tiny robot's optimum, Bolt's J ~ 0.07, the loop then proposed the
#: same rejected step for ever).
QP_PRIMAL_TOL = 1e-9
#: A linear row within this of its bound holds (it stays hard in the soft QP).
LINEAR_TOL = 1e-9


@dataclass
class SQPResult:
    """What a run of :func:`trust_region_sqp` ends with (scipy's OptimizeResult's names)."""

    x: np.ndarray
    status: int  # 0 converged, 1 iteration limit, 2 radius too small, 3 QP failed
    message: str
    nit: int
    nfev: int
    radius: float
    multipliers: np.ndarray  # of the carried inequality rows, then the equality rows
    history: list = field(default_factory=list)
    hessian: np.ndarray | None = None  # the last quasi-Newton Hessian (scaled variables)

    @property
    def success(self) -> bool:
        return self.status == 0


@dataclass
class Model:
    """The problem at one x as the SQP sees it: f, g, H (scaled), rows c <= 0, e = 0."""

    f: float
    g: np.ndarray
    H: np.ndarray
    c: np.ndarray
    C: np.ndarray
    e: np.ndarray
    E: np.ndarray
    #: the linear rows among c and e: they stay hard in the soft QP while they hold (the
    #: iterates never leave a bound that the start met, e.g. the feet's places on their treads)
    linear_c: np.ndarray | None = None
    linear_e: np.ndarray | None = None

    def violation(self) -> float:
        return float(np.maximum(self.c, 0.0).sum() + np.abs(self.e).sum())

    def worst(self) -> float:
        return float(max(np.max(self.c, initial=0.0), np.max(np.abs(self.e), initial=0.0)))


def trust_region_sqp(
    evaluate,
    y0: np.ndarray,
    maxiter: int = 100,
    tol: float = 1e-6,
    xtol: float = 1e-8,
    ftol: float = 1e-9,
    radius: float = RADIUS,
    multipliers: np.ndarray | None = None,
    record=None,
    hessian: np.ndarray | None = None,
) -> SQPResult:
    """Minimize by trust-region SQP; ``evaluate(y, jac)`` returns a :class:`Model` (its
    Jacobians only when ``jac``). ``multipliers`` (a neighbour's, optional) warm-start the
    first QP's active set and the merit's weight; ``record(y, model)`` is called per iteration."""
    import daqp

    y = np.asarray(y0, dtype=float).copy()
    m = evaluate(y, True)
    nfev = 1
    n = len(y)
    # the Lagrangian's Hessian: the cost's (or a neighbour's), then damped BFGS updates
    B = 0.5 * (m.H + m.H.T) if hessian is None else np.array(hessian, dtype=float)
    nu = 10.0 if multipliers is None else max(10.0, 2.0 * float(np.abs(multipliers).max()))
    lam = None if multipliers is None else np.asarray(multipliers, dtype=float)
    history: list = []
    status, message = 1, f"iteration limit ({maxiter})"
    for it in range(1, maxiter + 1):
        p, lam_new, soft = _step(daqp, m, B, radius, lam, n)
        if p is None:
            status, message = 3, "the QP subproblem failed"
            break
        lam = lam_new
        nu = max(nu, 1.5 * float(np.abs(lam).max(initial=0.0)) + 1e-3)
        pred = _predicted(m, B, p, nu)
        small = float(np.abs(p).max(initial=0.0)) <= xtol * max(1.0, float(np.abs(y).max()))
        # the cost's own predicted change (the merit's holds the rows' rounding, times nu)
        settled = abs(float(m.g @ p + 0.5 * p @ B @ p)) <= ftol * max(1.0, abs(m.f))
        if (small or settled) and m.worst() <= tol and not soft:
            status, message = 0, "converged: negligible step, every carried row within tol"
            history.append({"iteration": it, "cost": m.f, "violation": m.worst(), "radius": radius})
            if record is not None:
                record(y, m)
            break
        merit = m.f + nu * m.violation()
        trial = evaluate(y + p, True)  # with the Jacobians: most steps are taken
        nfev += 1
        ratio = _ratio(merit - (trial.f + nu * trial.violation()), pred)
        if ratio < GOOD and trial.violation() > m.violation():  # second-order correction
            d = _correction(m, trial)
            if d is not None and float(np.abs(p + d).max()) <= 1.5 * radius:
                again = evaluate(y + p + d, False)
                nfev += 1
                r2 = _ratio(merit - (again.f + nu * again.violation()), pred)
                if r2 > ratio:
                    p, trial, ratio = p + d, evaluate(y + p + d, True), r2
                    nfev += 1
        boundary = float(np.abs(p).max()) >= 0.99 * radius
        if ratio < POOR:  # (a step beyond the radius, within the QP's tolerance, shrinks it too)
            radius = 0.25 * min(radius, float(np.abs(p).max()))
        elif ratio > GOOD and boundary:
            radius = min(2.0 * radius, MAX_RADIUS)
        if ratio > ACCEPT:
            B = _bfgs(B, p, _lagrangian_gradient(trial, lam) - _lagrangian_gradient(m, lam))
            y, m = y + p, trial
        history.append({"iteration": it, "cost": m.f, "violation": m.worst(), "radius": radius})
        if record is not None:
            record(y, m)
        if radius < MIN_RADIUS:
            status, message = 2, f"trust radius below {MIN_RADIUS:g}"
            break
    return SQPResult(y, status, message, it, nfev, radius, lam, history, B)


def _ratio(actual: float, predicted: float) -> float:
    return actual / predicted if predicted > 0.0 else (1.0 if actual >= 0.0 else -1.0)


def _lagrangian_gradient(m: Model, lam: np.ndarray) -> np.ndarray:
    k = len(m.c)
    return m.g + m.C.T @ lam[:k] + (m.E.T @ lam[k:] if len(m.e) else 0.0)


def _bfgs(B: np.ndarray, s: np.ndarray, yv: np.ndarray) -> np.ndarray:
    """Powell's damped BFGS update of B (stays positive definite)."""
    Bs = B @ s
    sBs = float(s @ Bs)
    if sBs <= 1e-300:
        return B
    sy = float(s @ yv)
    theta = 1.0 if sy >= 0.2 * sBs else 0.8 * sBs / (sBs - sy)
    r = theta * yv + (1.0 - theta) * Bs
    return B - np.outer(Bs, Bs) / sBs + np.outer(r, r) / float(s @ r)


def _correction(m: Model, trial: Model) -> np.ndarray | None:
    """The second-order correction: the least-norm d with C_a d = -c_a(x + p) on the rows the
    QP step made active or violated (and E d = -e(x + p)), against the Maratos effect."""
    active = trial.c > -1e-8
    A = np.vstack((m.C[active], m.E))
    b = -np.concatenate((trial.c[active], trial.e))
    if not len(b):
        return None
    return np.linalg.lstsq(A, b, rcond=None)[0]


def _step(daqp, m: Model, B: np.ndarray, radius: float, lam, n: int):
    """The QP step (p, multipliers, soft): hard rows first, soft inequalities if infeasible."""
    A = np.vstack((m.C, m.E))
    upper = np.concatenate((np.full(n, radius), -m.c, -m.e))
    lower = np.concatenate((np.full(n, -radius), np.full(len(m.c), -np.inf), -m.e))
    sense = np.concatenate((np.zeros(n), np.zeros(len(m.c)), np.full(len(m.e), EQUALITY))).astype(
        np.intc
    )
    if lam is not None and len(lam) == len(m.c) + len(m.e):
        sense[n : n + len(m.c)][lam[: len(m.c)] > 0.0] = ACTIVE
    H = 0.5 * (B + B.T)
    w = np.linalg.eigvalsh(H)
    if w[0] < EIGEN_FLOOR * w[-1]:  # DAQP needs H positive definite
        H = H + (EIGEN_FLOOR * w[-1] - w[0]) * np.eye(n)
    for soft in (False, True):
        s = sense.copy()
        if soft:  # the rows may give, at a price (DAQP's soft constraints): the trust region and
            # the linear rows that hold now do not (p = 0 meets them: the QP stays feasible)
            keep_c = _holding(m.linear_c, m.c <= LINEAR_TOL)
            keep_e = _holding(m.linear_e, np.abs(m.e) <= LINEAR_TOL)
            s[n : n + len(m.c)][~keep_c] = SOFT
            s[n + len(m.c) :][~keep_e] = EQUALITY | SOFT
        p, _, flag, info = daqp.solve(H, m.g, A, upper, lower, s, primal_tol=QP_PRIMAL_TOL)
        if flag >= 1:
            return np.asarray(p), np.asarray(info["lam"])[n:], soft
    return None, lam, False


def _holding(linear: np.ndarray | None, holds: np.ndarray) -> np.ndarray:
    """The rows kept hard in the soft QP: linear ones that hold."""
    return holds & linear if linear is not None else np.zeros(len(holds), dtype=bool)


def _predicted(m: Model, B: np.ndarray, p: np.ndarray, nu: float) -> float:
    """The merit's reduction predicted by the QP model."""
    q = float(m.g @ p + 0.5 * p @ B @ p)
    lin = float(np.maximum(m.c + m.C @ p, 0.0).sum() + np.abs(m.e + m.E @ p).sum())
    return -q + nu * (m.violation() - lin)


def kkt_residual(g: np.ndarray, J: np.ndarray, values: np.ndarray, equalities: int = 0):
    """First-order optimality of a point: the multipliers lambda (>= 0 for the inequality rows,
    free for the last ``equalities`` rows) that minimize |g + J^T lambda| over the rows within
    reach of their bound, and that residual relative to |g|; with the complementarity
    max lambda_i |c_i|. Returns (relative residual, complementarity, lambda)."""
    from scipy.optimize import lsq_linear

    n_ineq = len(values) - equalities
    lo = np.concatenate((np.zeros(n_ineq), np.full(equalities, -np.inf)))
    if not len(values):
        return float(np.linalg.norm(g) / max(np.linalg.norm(g), 1e-300)), 0.0, np.zeros(0)
    res = lsq_linear(J.T, -g, bounds=(lo, np.full(len(values), np.inf)), method="bvls")
    lam = res.x
    resid = float(np.linalg.norm(g + J.T @ lam) / max(np.linalg.norm(g), 1e-300))
    comp = float(np.max(np.abs(lam[:n_ineq] * values[:n_ineq]), initial=0.0))
    return resid, comp, lam


def formulation_model(form, x0: np.ndarray, mask, G, h, margin=None, T=None):
    """(T, evaluate) of a formulation's problem for :func:`trust_region_sqp` in y = T^-1 x:
    the cost (divided by its value at x0), the path rows ``mask`` (enforced ``margin`` inside
    their limits), the linear path rows G x <= h, and the formulation's step rows (linear and
    nonlinear equalities and inequalities)."""
    # the cost relative to its start's (of order 1, as the normalized rows are: the merit adds
    # them; a robot of another size, e.g. Bolt's J ~ 0.07, keeps that balance)
    scale = max(form.cost(x0), 1e-9)
    T = scaling(form, x0, scale) if T is None else T
    lin_eq = form.linear_equalities()
    lin_in = form.linear_inequalities()
    Gs = np.vstack([G] + ([lin_in[0]] if lin_in is not None else []))
    hs = np.concatenate([h] + ([lin_in[1]] if lin_in is not None else []))
    margin = np.zeros(int(np.count_nonzero(mask))) if margin is None else margin
    GT = Gs @ T
    AT = None if lin_eq is None else lin_eq[0] @ T

    def evaluate(y: np.ndarray, jac: bool) -> Model:
        x = T @ y
        rows = form.path_rows(x, jac=jac).select(mask)
        c = [rows.values + margin, Gs @ x - hs]
        e = [] if lin_eq is None else [lin_eq[0] @ x - lin_eq[1]]
        C, E = [], []
        if jac:
            C += [rows.jacobian @ T, GT]
            E += [] if AT is None else [AT]
        if form.has_inequalities():
            v, J = form.inequalities(x, jac)
            c.append(v)
            C += [J @ T] if jac else []
        if form.has_equalities():
            v, J = form.equalities(x, jac)
            e.append(v)
            E += [J @ T] if jac else []
        n = len(y)
        model = Model(
            form.cost(x) / scale if not jac else 0.0,
            None, None, np.concatenate(c), None,
            np.concatenate(e) if e else np.zeros(0), None,
        )  # fmt: skip
        model.linear_c = np.zeros(len(model.c), dtype=bool)
        model.linear_c[len(rows.values) : len(rows.values) + len(hs)] = True
        model.linear_e = np.zeros(len(model.e), dtype=bool)
        model.linear_e[: 0 if lin_eq is None else len(lin_eq[1])] = True
        if jac:
            J, g = form.cost(x, gradient=True)
            model.f = J / scale
            model.g = (g @ T) / scale
            model.H = T.T @ form.cost_gauss_newton(x) @ T / scale
            model.C = np.vstack(C) if C else np.zeros((0, n))
            model.E = np.vstack(E) if E else np.zeros((0, n))
        return model

    return T, evaluate


#: A dense-grid row within this of its limit (normalized) may carry a KKT multiplier.
ACTIVE_TOL = 1e-4


def kkt_check(form, x: np.ndarray) -> dict:
    """First-order optimality of x on the dense grid: the gradient of the cost against the
    rows within :data:`ACTIVE_TOL` of their limits there (path rows and linear rows at every
    dense point, the formulation's step rows), with the multipliers of :func:`kkt_residual`.

    Returns ``residual`` (|grad J + J_a^T lambda| / |grad J|), ``complementarity`` (max
    lambda_i |c_i|, normalized rows), ``active`` (rows with a multiplier > 0) and ``rows``
    (the candidates)."""
    from ..limits import row_keys

    dense = form.dense_grid
    rows = form.path_rows(x, dense, jac=False)
    near = rows.values >= -ACTIVE_TOL
    points = np.unique(rows.point[near])
    g = form.cost(x, gradient=True)[1]
    parts_v, parts_j = [], []
    if len(points):
        at = form.path_rows(x, points, jac=True)
        want = np.isin(row_keys(at, False), row_keys(rows.select(near), False))
        parts_v.append(at.values[want])
        parts_j.append(at.jacobian[want])
    lin = form.linear_values(x, dense)
    keep = lin.values >= -ACTIVE_TOL
    parts_v.append(lin.values[keep])
    parts_j.append(lin.jacobian[keep])
    for rows_of in (form.linear_inequalities(), form.inequalities(x) if form.has_inequalities()
                    else None):  # fmt: skip
        if rows_of is None:
            continue
        if len(rows_of[0]) and rows_of[0].ndim == 2:  # linear: (G, h)
            G, h = rows_of
            v, J = G @ x - h, G
        else:
            v, J = rows_of
        keep = v >= -ACTIVE_TOL
        parts_v.append(v[keep])
        parts_j.append(J[keep])
    eq_v, eq_j = [], []
    if (lin_eq := form.linear_equalities()) is not None:
        eq_v.append(lin_eq[0] @ x - lin_eq[1])
        eq_j.append(lin_eq[0])
    if form.has_equalities():
        v, J = form.equalities(x)
        eq_v.append(v)
        eq_j.append(J)
    values = np.concatenate(parts_v + eq_v)
    J = np.vstack(parts_j + eq_j) if len(values) else np.zeros((0, len(x)))
    n_eq = int(sum(len(v) for v in eq_v))
    resid, comp, lam = kkt_residual(g, J, values, n_eq)
    return {
        "residual": resid,
        "complementarity": comp,
        "active": int(np.count_nonzero(lam[: len(values) - n_eq] > 0.0)) + n_eq,
        "rows": int(len(values)),
    }


def scaling(form, x: np.ndarray, scale: float) -> np.ndarray:
    """T with x = T y: y = L^T x, L L^T the Gauss-Newton Hessian of cost / ``scale`` at x
    (regularized by 1e-8 I)."""
    H = form.cost_gauss_newton(x) / scale
    return np.linalg.inv(np.linalg.cholesky(H + 1e-8 * np.eye(len(x))).T)
