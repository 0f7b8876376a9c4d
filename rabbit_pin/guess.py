"""Starting points of the time-polynomial formulation: the deterministic initial guess and
the multi-start.

Initial guess (deterministic). The straight line between the boundary configurations drives the
swing foot through the stair nosing, so (1) the swing hip and knee coefficients are bent by the
amount, from a fixed small grid, that gives the largest clearance, then (2) a least-squares fit
drives tau_v toward 0 at the samples, penalizing lost clearance and (weakly) torque, and (3) a
second fit from there penalizes every violated limit (torque, friction, F_z, speed) as well.

Multi-start (:func:`multistart`): that guess and seeded random starts around the straight line,
each made near-feasible by least squares and solved by SLSQP on every row at the samples (cheap
for 5 (n - 1) coefficients); the best is refined by SLSQP with dense-grid exchange.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import least_squares, minimize

from .formulations import TimePolynomial
from .formulations.base import Formulation, RowCache
from .limits import dense_check
from .motion import Dynamics
from .solution import FEASIBILITY_TOL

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
    param = tr.param
    nf = param.degree - 1
    z0 = param.straight_line().reshape(5, nf)
    prof = np.sin(np.pi * np.arange(1, nf + 1) / param.degree)

    def worst_clearance(z):
        rows = tr.path_rows(z.ravel(), jac=False)
        return rows.values[rows.kind == "clearance"].max()

    best, best_val = z0, worst_clearance(z0)
    for d4 in (0.0, -0.3, -0.6, -0.9, -1.2):
        for d5 in (0.0, 0.4, 0.8, 1.2, 1.6):
            z = z0.copy()
            z[3] += d4 * prof
            z[4] += d5 * getattr(tr.robot, "knee_direction", 1.0) * prof
            val = worst_clearance(z)
            if val < best_val - 1e-9:
                best, best_val = z, val
    z = best.ravel()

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


#: Multi-start: spread [rad] of the seeded random starts around the straight line.
START_SPREAD = 0.5


def _penalty_fit(tr: TimePolynomial, z: np.ndarray, max_nfev: int = 100) -> np.ndarray:
    """Least squares on every violated row at the samples (plus a weak cost term): a point
    near the feasible set, from any start."""
    G, h, _ = tr.linear_path_rows()
    quad_w = np.sqrt(tr.quad_weights)
    w = 1e-4

    def residual(z, jac=False):
        rows = tr.path_rows(z, jac=jac)
        lin = G @ z - h
        quad = Dynamics.along(tr.robot, tr.problem.stance, tr.quadrature(z, jac)[0], jac)
        iq = quad.idd
        r = np.concatenate(
            (w * (quad_w[:, None] * iq.u).ravel(), np.maximum(rows.values, 0.0), np.maximum(lin, 0))
        )
        if not jac:
            return r
        J_u = w * (quad_w[:, None, None] * quad.dtau_dx[:, 1:]).reshape(-1, len(z))
        return np.vstack(
            (J_u, rows.jacobian * (rows.values > 0.0)[:, None], G * (lin > 0.0)[:, None])
        )

    fit = least_squares(
        residual,
        z,
        jac=lambda z: residual(z, jac=True),
        method="trf",
        max_nfev=max_nfev,
        xtol=1e-12,
        ftol=1e-12,
    )
    return fit.x


def _sample_violation(tr: TimePolynomial, z: np.ndarray) -> float:
    rows = tr.path_rows(z, jac=False)
    lin = tr.linear_values(z)
    return max(float(rows.values.max()), float(lin.values.max()))


def _slsqp_all_rows(tr: TimePolynomial, z: np.ndarray, maxiter: int = 200):
    """SLSQP with every row at the optimizer's samples (no pruning; the cost scaled by its
    value at the start). Fast for the few coefficients of a step, but fragile far from the
    feasible set: used on near-feasible starts only."""
    G, h, _ = tr.linear_path_rows()
    cache = RowCache(tr)
    scale = max(tr.cost(z), 1.0)
    cons = [
        {
            "type": "ineq",
            "fun": lambda x: -cache.get(x).values,
            "jac": lambda x: -cache.get(x).jacobian,
        },
        {"type": "ineq", "fun": lambda x: h - G @ x, "jac": lambda x: -G},
    ]
    with np.errstate(all="ignore"):
        res = minimize(
            lambda x: tr.cost(x) / scale,
            z,
            jac=lambda x: tr.cost(x, gradient=True)[1] / scale,
            method="SLSQP",
            constraints=cons,
            options={"maxiter": maxiter, "ftol": 1e-9},
        )
    return res


def multistart(
    tr: TimePolynomial, starts: int, first: np.ndarray | None = None, seed: int = 0
) -> tuple[np.ndarray, list[dict]]:
    """Best of several local solves at the optimizer's samples, then refined on the dense grid.

    Start 0 is ``first`` (default :func:`initial_guess`); the others are the straight line plus
    seeded normal noise of ``START_SPREAD`` rad on every free coefficient. Each start is pulled
    near the feasible set by a least-squares fit of the violated rows, then solved by SLSQP with
    every row at the samples. The cheapest start feasible at the samples is then refined by
    SLSQP with dense-grid exchange (the violated dense times join ``tr``'s grid, which the
    caller's rounds keep). Returns z, one record per start (``cost``, ``violation``) and the
    refinement's ``converged`` (SLSQP converged and every limit met on the dense grid),
    ``iterations`` and ``message``.
    """
    rng = np.random.default_rng(seed)
    line = tr.param.straight_line()
    records, best, best_cost, best_status, best_nit = [], None, np.inf, -1, 0
    for k in range(starts):
        if k == 0:
            z = initial_guess(tr) if first is None else first
        else:
            z = line + START_SPREAD * rng.standard_normal(line.shape)
        t0 = time.perf_counter()
        z = _penalty_fit(tr, z)
        res = _slsqp_all_rows(tr, z)
        z = res.x
        viol = _sample_violation(tr, z) if np.all(np.isfinite(z)) else np.inf
        cost = tr.cost(z) if np.isfinite(viol) else np.inf
        ok = viol <= FEASIBILITY_TOL and np.isfinite(cost)
        records.append(
            {
                "start": k,
                "cost": float(cost),
                "violation": float(viol),
                "feasible": bool(ok),
                "slsqp_status": int(res.status),
                "iterations": int(res.nit),
                "time": time.perf_counter() - t0,
            }
        )
        if ok and cost < best_cost:
            best, best_cost, best_status, best_nit = z, cost, int(res.status), int(res.nit)
    none = {"converged": False, "iterations": 0, "message": "no start feasible at the samples"}
    if best is None:  # the rounds start from start 0
        return (initial_guess(tr) if first is None else first), records, none
    z, last = best, best_status
    refined = {"converged": False, "iterations": best_nit, "message": f"SLSQP status {last}"}
    for _ in range(10):  # dense-grid exchange, SLSQP on every row
        check = dense_check(tr, z, FEASIBILITY_TOL)
        if check.worst <= FEASIBILITY_TOL:
            refined["converged"] = last == 0
            break
        tr.set_grid(np.concatenate((tr.grid, check.bad_points)))
        res = _slsqp_all_rows(tr, z)
        refined["iterations"] += int(res.nit)
        refined["message"] = f"SLSQP status {res.status}: {res.message}"
        last = int(res.status)
        if res.status != 0 or not np.isfinite(tr.cost(res.x)):
            break  # the rounds take over from the last point
        z = res.x
    return z, records, refined
