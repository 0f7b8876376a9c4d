"""Starting points of the time-polynomial formulation: the deterministic initial guess and
the multi-start.

Initial guess (deterministic). The straight line between the boundary configurations drives the
swing foot through the stair nosing, so (1) the swing hip and knee coefficients are bent by the
amount, from a fixed small grid, that gives the largest clearance, then (2) a least-squares fit
drives tau_v toward 0 at the samples, penalizing lost clearance and (weakly) torque, and (3) a
second fit from there penalizes every violated limit (torque, friction, F_z, speed) as well.

Multi-start (:func:`multistart`): deterministic bent straight lines, then seeded random starts
around the straight line (the least-squares guess above only if none converges), each solved by
SLSQP in scaled variables on the rows near their limit at the samples, re-solved with more rows
while one it left out is violated, then with dense-grid exchange (:func:`local_solve`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from scipy.optimize import least_squares, minimize
from threadpoolctl import threadpool_limits

from ..formulations import TimePolynomial, formulation_for
from ..formulations.base import Formulation, RowCache, merge_grid
from ..limits import near_rows
from ..motion import Dynamics
from ..processes import forked_map
from ..solution import FEASIBILITY_TOL
from .dense import dense_check
from .sqp import scaling

#: Weights of the initial guess's least squares: the penalty on violated rows and the torque
#: regularization, relative to tau_v [N m] in RABBIT's torque unit.
PENALTY_WEIGHT = 30.0
TORQUE_WEIGHT = 0.03

#: The least-squares stages of the initial guess: which limits each one penalizes.
GUESS_STAGES = (("clearance",), ("clearance", "torque", "friction", "normal", "speed"))
#: RABBIT's weight x leg length [N m] (40 kg, 0.8 m): the initial guess's torque unit.
GUESS_TORQUE_SCALE = 40.0 * 9.81 * 0.8


def torque_unit(tr: Formulation) -> float:
    """The robot's weight x leg length relative to RABBIT's (exactly 1.0 for RABBIT).

    The initial guess's residuals and the cost the optimizer sees are divided by it (the cost
    by its square), so that their fixed weights and tolerances, tuned on RABBIT, mean the same
    on a robot of another size; the optimum and the reported cost are unchanged.
    """
    leg = tr.robot.legs[tr.problem.stance]
    return tr.weight * (leg.femur_length + leg.tibia_length) / GUESS_TORQUE_SCALE


def initial_guess(tr: TimePolynomial, stages: int = 2) -> np.ndarray:
    """Deterministic start: straight line, swing leg bent to clear the stairs, then a
    least-squares fit of tau_v -> 0 with every violated limit as a penalty (and weak torque)."""

    def worst_clearance(z):
        rows = tr.path_rows(z, jac=False)
        return rows.values[rows.kind == "clearance"].max()

    z = tr.straight_line()
    best = worst_clearance(z)
    for d4 in (0.0, -0.3, -0.6, -0.9, -1.2):
        for d5 in (0.0, 0.4, 0.8, 1.2, 1.6):
            zb = bent_line(tr, d4, d5)
            val = worst_clearance(zb)
            if val < best - 1e-9:
                z, best = zb, val

    # torques in units of the robot's weight x leg length, relative to RABBIT's (1 for RABBIT),
    # so that the weights below balance tau_v, u and the penalties alike on any robot
    tq = torque_unit(tr)
    quad_w = np.sqrt(tr.quad_weights) / tq

    G, h, _ = tr.linear_path_rows()

    def residual(z, jac=False, penalize=("clearance",)):
        rows = tr.path_rows(z, jac=jac)
        cl = np.isin(rows.kind, penalize)
        lin = (G @ z - h) if "speed" in penalize else np.zeros(0)
        Gp = G if "speed" in penalize else G[:0]
        _, grid = tr.dynamics(z, None, jac)
        idd = grid.idd
        quad = Dynamics.along(tr.robot, tr.problem.stance, tr.quadrature(z, jac)[0], jac)
        iq = quad.idd
        relu = np.maximum(rows.values[cl], 0.0)
        r = np.concatenate(
            (
                idd.tau_v / tq,
                PENALTY_WEIGHT * relu,
                PENALTY_WEIGHT * np.maximum(lin, 0.0),
                TORQUE_WEIGHT * (quad_w[:, None] * iq.u).ravel(),
            )
        )
        if not jac:
            return r
        J_tv = grid.dtau_dx[:, 0] / tq
        J_cl = PENALTY_WEIGHT * rows.jacobian[cl] * (rows.values[cl] > 0.0)[:, None]
        J_u = quad.dtau_dx[:, 1:]
        J_u = TORQUE_WEIGHT * (quad_w[:, None, None] * J_u).reshape(-1, len(z))
        J_lin = PENALTY_WEIGHT * Gp * (lin > 0.0)[:, None]
        return np.vstack((J_tv, J_cl, J_lin, J_u))

    # stage A: tau_v -> 0 keeping the clearance; stage B from there: every limit penalized
    for penalize in GUESS_STAGES[:stages]:
        z = least_squares(
            lambda z, p=penalize: residual(z, penalize=p),
            z,
            jac=lambda z, p=penalize: residual(z, jac=True, penalize=p),
            method="trf",
            max_nfev=300,
            xtol=1e-10,
            ftol=1e-10,
        ).x
    return z


#: The multi-start's deterministic starts: the straight line between the boundary postures with
#: the swing hip (q4) and swing knee (q5) coefficients bent by (d_hip, d_knee) x sin(pi i / n)
#: [rad]; the first two are the default. (0, 1.6) reaches the default climb's optimum in the
#: fewest iterations; (-0.9, 1.0) and (-0.9, 1.6) reach the best known optimum of the default
#: climb and of the calibration at 41 samples and on the dense grid, from the start itself and
#: from 15 (resp. 4) starts perturbed by 1e-12 relative, with BLAS single-threaded as in the
#: solve. (-0.9, 1.2), the second start before, failed the calibration unperturbed and 1 of 4
#: perturbed: a last-digit change of the kinematics had flipped its basin. Starts that fit tau_v
#: first (:func:`initial_guess`) land in worse basins on the calibration problem.
BENT_STARTS = ((0.0, 1.6), (-0.9, 1.0), (-0.9, 1.6), (-0.3, 1.2))
#: The deterministic starts of a descent (rise < 0): the swing hip bent forward. Of the climb's
#: starts none reaches a descent's best known optimum (that of the least-squares guess): on the
#: README's 20 cm descent both default starts fail and the fallback took 4.6 s. (0.6, 0.8)
#: reaches it on the 10, 15 and 20 cm descents (964.535 at 20 cm from itself and from 5 starts
#: perturbed by 1e-12 relative); (0.3, 0.4), the cheapest, reaches it at 10 and 15 cm.
DESCENT_STARTS = ((0.6, 0.8), (0.3, 0.4), (0.6, 1.2), (0.3, 0.8))
#: Starts of the default solve (one per core of a 2-core machine).
DEFAULT_STARTS = 2
#: Spread [rad] of the seeded random starts around the straight line (starts beyond the
#: deterministic ones, :func:`bent_starts`).
START_SPREAD = 0.5
#: Dense-grid exchange rounds of one start.
EXCHANGE_ROUNDS = 10
#: SLSQP's stopping tolerance on the scaled cost in the multi-start.
START_FTOL = 1e-9
#: The iteration limit of each SLSQP solve of a start (the solve's ``maxiter`` caps it).
START_MAXITER = 200


def bent_line(tr: TimePolynomial, d_hip: float, d_knee: float, line=None) -> np.ndarray:
    """The straight line (``line``, default the formulation's) with the swing hip and swing
    knee coefficients bent (knee the way the robot's knees bend); the variables after the
    path's (free ends) are kept."""
    degree = tr.problem.degree
    nf = degree - 1
    line = tr.straight_line() if line is None else line
    z = line[: 5 * nf].reshape(5, nf).copy()
    prof = np.sin(np.pi * np.arange(1, nf + 1) / degree)
    z[3] += d_hip * prof
    z[4] += d_knee * tr.robot.knee_direction * prof
    return np.concatenate((z.ravel(), line[5 * nf :]))


def bent_starts(tr: TimePolynomial) -> tuple[tuple[float, float], ...]:
    """The (d_hip, d_knee) of the deterministic starts: :data:`DESCENT_STARTS` for a descent,
    :data:`BENT_STARTS` otherwise."""
    return DESCENT_STARTS if tr.problem.stairs.rise < 0.0 else BENT_STARTS


def start_points(tr: TimePolynomial, starts: int, seed: int, first=None) -> list:
    """The multi-start's starting points: ``first`` (if given), then the bent lines
    (:func:`bent_starts`) of each starting posture (a free posture's ``posture_starts``: the
    problem's and the posture rules'; otherwise the problem's alone), each bend for every
    posture before the next bend, then seeded random ones around the straight line (its path
    variables), ``starts`` in all (plus ``first``)."""
    out = [] if first is None else [np.asarray(first, dtype=float)]
    lines = tr.posture_starts() if hasattr(tr, "posture_starts") else [tr.straight_line()]
    bent = [bent_line(tr, *d, line=line) for d in bent_starts(tr) for line in lines]
    out += bent[:starts]
    rng = np.random.default_rng(seed)
    line = tr.straight_line()
    path = 5 * (tr.problem.degree - 1)
    while len(out) < starts + (first is not None):
        noise = np.zeros(line.shape)
        noise[:path] = START_SPREAD * rng.standard_normal(path)
        out.append(line + noise)
    return out


def default_starts(tr: Formulation) -> int:
    """The multi-start's starts when none are asked for: :data:`DEFAULT_STARTS` (one per core
    of a 2-core machine), for each starting posture of a free posture."""
    if hasattr(tr, "posture_starts") and tr.problem.free_posture:
        return len(tr.posture_starts()) * DEFAULT_STARTS
    return DEFAULT_STARTS


def _slsqp_rows(
    tr: TimePolynomial, z: np.ndarray, mask=None, lmask=None, maxiter: int = START_MAXITER
):
    """SLSQP on the path rows ``mask`` (default all) and linear path rows ``lmask`` at the
    optimizer's samples, in scaled variables.

    SLSQP works in y = L^T z, L L^T the Gauss-Newton Hessian of the cost (divided by its
    value at the start) at z: its BFGS model then starts from the right curvature, and a
    warm re-solve of the dense-grid exchange takes 4-7 iterations instead of 15-60. The
    formulation's linear equalities and inequalities (a periodic step) are included.
    """
    G, h, _ = tr.linear_path_rows()
    if lmask is not None:
        G, h = G[lmask], h[lmask]
    cache = RowCache(tr, mask)
    scale = max(tr.cost(z), 1.0)
    T = scaling(tr, z, scale)  # z = T y
    cons = [
        {
            "type": "ineq",
            "fun": lambda y: -cache.get(T @ y).values,
            "jac": lambda y: -cache.get(T @ y).jacobian @ T,
        },
        {"type": "ineq", "fun": lambda y: h - G @ (T @ y), "jac": lambda y: -G @ T},
    ]
    if (eq := tr.linear_equalities()) is not None:
        A, b = eq
        cons.append({"type": "eq", "fun": lambda y: A @ (T @ y) - b, "jac": lambda y: A @ T})
    if (ineq := tr.linear_inequalities()) is not None:
        Gp, hp = ineq
        cons.append({"type": "ineq", "fun": lambda y: hp - Gp @ (T @ y), "jac": lambda y: -Gp @ T})
    if tr.multistart_rows:  # the formulation's nonlinear step rows (free ends)
        cons += _step_constraints(tr, T)
    with np.errstate(all="ignore"):
        res = minimize(
            lambda y: tr.cost(T @ y) / scale,
            np.linalg.solve(T, z),
            jac=lambda y: (tr.cost(T @ y, gradient=True)[1] / scale) @ T,
            method="SLSQP",
            constraints=cons,
            options={"maxiter": maxiter, "ftol": START_FTOL},
            callback=_settled(lambda y: tr.cost(T @ y), cons),
        )
    if res.status == 99:  # stopped by _settled: converged in this project's sense
        res.status, res.message = 0, "cost settled, every carried row within the tolerance"
    res.x = T @ res.x
    return res


def _step_constraints(tr: Formulation, T: np.ndarray) -> list[dict]:
    """SLSQP's constraints (in y, x = T y) of the formulation's nonlinear equalities and
    inequalities (c <= 0)."""
    cons = []
    if tr.has_equalities():
        cons.append(
            {
                "type": "eq",
                "fun": lambda y: tr.equalities(T @ y, False)[0],
                "jac": lambda y: tr.equalities(T @ y)[1] @ T,
            }
        )
    if tr.has_inequalities():
        cons.append(
            {
                "type": "ineq",
                "fun": lambda y: -tr.inequalities(T @ y, False)[0],
                "jac": lambda y: -tr.inequalities(T @ y)[1] @ T,
            }
        )
    return cons


#: SLSQP stops (:func:`_settled`) once its cost has moved less than this, relative, over two
#: iterations while every row it carries is within ``FEASIBILITY_TOL``.
SETTLED_COST = 1e-7


def _settled(cost: Callable, cons: list) -> Callable:
    """SLSQP's callback that ends a solve whose cost has settled and whose carried rows are
    within the feasibility tolerance. SLSQP's own test asks the *sum* of the violations
    below ftol (1e-9 here): on the default climb's second start it spent 35 of a re-solve's
    55 evaluations in line searches polishing a 5e-7 tau_v violation at a settled cost."""
    history: list[float] = []

    def stop(y: np.ndarray) -> None:
        history.append(cost(y))
        if len(history) < 3:
            return
        a, b, c = history[-3:]
        if max(abs(c - b), abs(b - a)) > SETTLED_COST * max(abs(c), 1.0):
            return
        worst = 0.0
        for con in cons:
            v = np.asarray(con["fun"](y))
            worst = max(worst, float(np.max(np.abs(v) if con["type"] == "eq" else -v, initial=0.0)))
        if worst <= FEASIBILITY_TOL:
            raise StopIteration

    return stop


#: Re-solves of one start when a row it did not carry ends up violated at the samples.
ROW_EXCHANGES = 6


def _pruned_solve(tr: TimePolynomial, z: np.ndarray, kept: set, maxiter: int = START_MAXITER):
    """SLSQP on the rows near their limit (:func:`~rabbit_pin.limits.near_rows`), re-solved
    warm with more rows while a row it left out is violated at the samples: SLSQP's work
    grows with its rows, and most of the ~2000 rows of a step are far from their limits."""
    G, h, lin_info = tr.linear_path_rows()
    res, nit = None, 0
    for _ in range(ROW_EXCHANGES):
        rows, lin = tr.path_rows(z, jac=False), G @ z - h
        mask, lmask = near_rows(tr, rows, lin, lin_info, kept)
        if res is not None:
            left_out = np.concatenate((rows.values[~mask], lin[~lmask]))
            if left_out.max(initial=-np.inf) <= FEASIBILITY_TOL:
                return res, nit
        res = _slsqp_rows(tr, z, mask, lmask, maxiter)
        nit += int(res.nit)
        if res.status != 0 or not np.all(np.isfinite(res.x)):
            return res, nit
        z = res.x
    res.status = -1  # still violating rows it left out
    return res, nit


def local_solve(tr: TimePolynomial, z: np.ndarray, maxiter: int = START_MAXITER) -> tuple:
    """One start: SLSQP on the rows near their limit at the samples (re-solved with more
    while one it left out is violated), then the dense-grid exchange (the violated dense
    points join ``tr``'s grid and SLSQP re-solves warm, no margins). Returns z, converged
    (SLSQP status 0 and feasible on the dense grid) and the iterations."""
    z, outcome, nit = _exchange(tr, z, maxiter)
    return z, outcome == "converged", nit


def _solved(tr: TimePolynomial, res) -> bool:
    """Whether a re-solve of the exchange ended converged at a finite cost."""
    return res.status == 0 and bool(np.isfinite(tr.cost(res.x)))


def _exchange(tr: TimePolynomial, z: np.ndarray, maxiter: int = START_MAXITER) -> tuple:
    """:func:`local_solve`'s solve and dense-grid exchange from z: (z, outcome, iterations),
    outcome "converged", "failed" (the first solve) or "re-solve failed" (after an
    exchange; z is then the last converged one)."""
    kept: set = set()
    res, nit = _pruned_solve(tr, z, kept, maxiter)
    if res.status != 0 or not np.all(np.isfinite(res.x)):
        return res.x, "failed", nit
    z = res.x
    for _ in range(EXCHANGE_ROUNDS):
        check = dense_check(tr, z, FEASIBILITY_TOL)
        if check.worst <= FEASIBILITY_TOL:
            return z, "converged", nit
        # the runs' ends and peaks first; the whole runs if that re-solve fails
        every = merge_grid(np.concatenate((tr.grid, check.bad_points)), tr.end)
        tr.set_grid(np.concatenate((tr.grid, check.run_points())))
        res, more = _pruned_solve(tr, z, kept, maxiter)
        nit += more
        if not _solved(tr, res) and len(every) > len(tr.grid):
            tr.set_grid(every)
            res, more = _pruned_solve(tr, z, kept, maxiter)
            nit += more
        if not _solved(tr, res):
            return z, "re-solve failed", nit
        z = res.x
    return z, "failed", nit


def _run_start(job) -> dict:
    """One start of :func:`multistart` (runs in a worker process, or here): from z0, on the
    formulation's grid or on ``grid`` (a retry)."""
    robot, problem, k, z0, grid, maxiter = job
    t0 = time.perf_counter()
    tr = formulation_for(robot, problem)
    if grid is not None:
        tr.set_grid(grid)
    with threadpool_limits(limits=1, user_api="blas"):
        z, outcome, nit = _exchange(tr, z0, maxiter)
        finite = bool(np.all(np.isfinite(z)))
        viol = dense_check(tr, z, FEASIBILITY_TOL).worst if finite else np.inf
        cost = tr.cost(z) if finite else np.inf
    return {
        "start": k,
        "cost": float(cost),
        "violation": float(viol),
        "feasible": bool(outcome == "converged" and viol <= FEASIBILITY_TOL),
        "iterations": nit,
        "time": time.perf_counter() - t0,
        "retry": grid is not None,
        "z": z,
        "z0": z0,
        "grid": tr.grid,
        "outcome": outcome,
    }


def multistart(
    tr: TimePolynomial,
    points: list,
    workers: int = 1,
    early: Callable[[dict], None] | None = None,
    maxiter: int = START_MAXITER,
) -> tuple[dict | None, list]:
    """Solve every start (:func:`local_solve`) and return the best converged one and a record
    per start (``start``, ``cost``, ``violation``, ``feasible``, ``iterations``, ``time``,
    ``retry``).

    The starts run on ``workers`` processes (forked, so nothing is rebuilt). Each is
    independent and single-threaded, and the best is the cheapest feasible by (cost rounded
    to 1e-6, start index), so the result does not depend on the number of workers. If none
    converges, the starts whose warm re-solve failed after a dense-grid exchange (SLSQP far
    outside the rows the exchange added) are solved once more from their starting points on
    the grids they grew (records with ``retry`` True).

    ``early`` (optional) is called here, in this process, with the first feasible result that
    arrives while other starts are still running on the workers and a core is idle, before
    they end: a solve certifies that candidate meanwhile (the best is often the first to
    finish). It never changes which start is best. ``maxiter`` caps every SLSQP solve of a
    start (the solve's own iteration limit, honoured here too).
    """
    jobs = [(tr.robot, tr.problem, k, z, None, maxiter) for k, z in enumerate(points)]
    results = _run_jobs(jobs, workers, early)
    if not any(r["feasible"] for r in results):
        again = [
            (tr.robot, tr.problem, r["start"], r["z0"], r["grid"], maxiter)
            for r in results
            if r["outcome"] == "re-solve failed" and len(r["grid"]) > len(tr.grid)
        ]
        results += _run_jobs(again, workers)
    good = [r for r in results if r["feasible"]]
    best = min(good, key=lambda r: (round(r["cost"], 6), r["start"])) if good else None
    hidden = ("z", "z0", "grid", "outcome")
    records = [{k: v for k, v in r.items() if k not in hidden} for r in results]
    return best, records


def _run_jobs(jobs: list, workers: int, early: Callable[[dict], None] | None = None) -> list[dict]:
    """:func:`_run_start` of every job, on ``workers`` forked processes (results in job order);
    ``early`` as in :func:`multistart`."""
    return forked_map(_run_start, jobs, workers, early)
