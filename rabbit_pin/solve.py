"""Solve a :class:`~rabbit_pin.problem.ClimbProblem`: initial guess, scipy driver, Solution.

Driver. ``scipy.optimize.minimize(method="trust-constr")`` (or ``"SLSQP"``, the
variable-metric SQP family the paper used) with the analytic gradient and constraint Jacobians
of :class:`~rabbit_pin.transcription.Transcription`. trust-constr's Hessian model is the
Gauss-Newton matrix of the cost, 2 sum w (du/dz)^T (du/dz), with the constraints linearized
(their curvature left out; a BFGS update of it stalled at tiny trust radii); with
``derivatives="fd"`` it falls back to BFGS, and SLSQP keeps its own BFGS. trust-constr slows
steeply with the number of inequality rows, so a round passes it only the rows that are near
their limit at the round's start (every tau_v row always); after each round every row is checked
on the dense grid (``dense_factor`` times finer) and the times where one is violated join the
optimizer's grid for the next round, warm-started; rows that joined a round stay in the later
ones; from the third round on, a kind of limit still violated between samples is enforced at
the samples that much (plus 0.1 %, ``ROUND_MARGIN``) inside its limit, so the overshoot stays
inside it (faded to 0 at lift-off and touch-down for clearance and joint ranges). A solution
is a success only if the optimizer converged *and* no limit is violated on the dense grid.

Initial guess (deterministic). The straight line between the boundary configurations drives the
swing foot through the stair nosing, so (1) the swing hip and knee coefficients are bent by the
amount, from a fixed small grid, that gives the largest clearance, then (2) a least-squares fit
drives tau_v toward 0 at the samples, penalizing lost clearance and (weakly) torque, and (3) a
second fit from there penalizes every violated limit (torque, friction, F_z, speed) as well.

Multi-start (``starts > 1``, :func:`multistart`): that guess and seeded random starts around the
straight line, each made near-feasible by least squares and solved by SLSQP on every row at the
samples (cheap for 5 (n - 1) coefficients); the best is refined by SLSQP with dense-grid
exchange. If that ends converged and feasible on the dense grid it is the solution; otherwise
the rounds above continue from it.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import BFGS, LinearConstraint, NonlinearConstraint, least_squares, minimize
from threadpoolctl import threadpool_limits

from .errors import InvalidArgumentError, RabbitPinError, SolutionFileError
from .model import Biped, load_rabbit
from .periodic import (
    MIN_IMPULSE,
    MIN_LIFTOFF_SPEED,
    check_periodic_ends,
    impact_metrics,
    periodic_rows,
    project,
)
from .problem import ClimbProblem
from .trajectory import Polynomial
from .transcription import Rows, Transcription, _dz, joint_ranges

SOLVERS = ("trust-constr", "SLSQP")
#: |tau_v| allowed on the dense grid in zero-dynamics mode "exact" (rounding error) [N m].
EXACT_TAU_V_TOL = 1e-6
DERIVATIVES = ("analytic", "fd")
#: A row joins a round when its normalized value exceeds -threshold (kind -> threshold).
ROW_THRESHOLDS = {
    "torque": 0.3,
    "friction": 0.25,
    "normal": 0.3,
    "clearance": 3.0,
    "speed": 0.3,
    "joint_range": 0.1,
}
VERBOSE = 0


def _hessian_name(solver: str, derivatives: str) -> str:
    if solver == "SLSQP":
        return "SLSQP's own BFGS"
    if derivatives == "fd":
        return "BFGS (cost and constraints)"
    return "Gauss-Newton (cost), constraint curvature omitted"


def _zero_hessian(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Constraint curvature left out: Gauss-Newton cost model with linearized constraints."""
    return np.zeros((len(x), len(x)))


CONSTRAINT_HESS = _zero_hessian
GTOL, XTOL, BARRIER_TOL = 1e-3, 1e-7, 1e-7  # trust-constr: optimality, trust radius, barrier
FEASIBILITY_TOL = 1e-6
#: SLSQP's stopping tolerance on the change of the scaled cost J / J(start).
SLSQP_FTOL = 1e-8
#: After a round that left a kind of limit violated on the dense grid by v (normalized), the
#: sampled rows of that kind are enforced ROUND_MARGIN + v inside their limit, so the smooth
#: overshoot between samples stays inside it.
ROUND_MARGIN = 1e-3
#: Rounds before this one only add the violated times (exchange); from it on, margins as well.
MARGIN_FROM_ROUND = 2


# ------------------------------------------------------------------------------ metrics
def metrics(robot: Biped, problem: ClimbProblem, t, q, dq, ddq) -> dict:
    """Every reported metric, from a trajectory sampled on a grid.

    Returns a dict of plain floats/lists: ``max_abs_u`` (per joint, [N m]), ``max_abs_u_all``,
    ``max_abs_dq`` [rad/s], ``max_friction`` (max |F_x|/F_z), ``min_fz`` [N], ``max_abs_tau_v``
    [N m], ``min_clearance`` [m] (exact swing-tibia distance to the stairs where the full margin
    applies), ``min_clearance_slack`` [m] (clearance minus the ramped requirement, over the whole
    swing), ``joint_range_slack`` [rad], ``boundary_error`` [rad], ``cost_trapezoid`` and
    ``violations`` (per limit, physical units, 0 when met) and ``max_violation`` (normalized by
    each limit).
    """
    lim, T = problem.limits, problem.duration
    idd = robot.inverse_dynamics(q, dq, ddq, problem.stance)
    u, tau_v, fx, fz = idd.u, idd.tau_v, idd.grf[:, 0], idd.grf[:, 1]
    friction = np.abs(fx) / np.where(fz > 0.0, fz, np.nan)
    pts = robot.points(q, problem.stance)
    clear = problem.stairs.segment_clearance(pts["swing_foot"], pts["swing_knee"])
    ramp = lim.clearance_ramp * T
    need = lim.clearance * np.clip(np.minimum(t, T - t) / ramp, 0.0, 1.0)
    interior = (t > 0.0) & (t < T)
    full = (t >= ramp) & (t <= T - ramp)
    range_slack = np.inf
    range_violation = 0.0
    for row, off, lo, hi, _ in joint_ranges(robot, problem):
        val = q @ row + off
        range_slack = min(range_slack, float(np.min(np.minimum(val - lo, hi - val))))
        range_violation = max(range_violation, float(np.max(np.maximum(lo - val, val - hi))))
    violations = {
        "torque": max(0.0, float(np.abs(u).max() - lim.torque)),
        "speed": max(0.0, float(np.abs(dq).max() - lim.speed)),
        "friction": max(0.0, float(np.max(np.abs(fx) - lim.mu * fz))),
        "normal": max(0.0, float(lim.normal_force - fz.min())),
        "clearance": max(0.0, float(np.max((need - clear)[interior]))) if interior.any() else 0.0,
        "joint_range": max(0.0, range_violation),
    }
    scales = {
        "torque": lim.torque,
        "speed": lim.speed,
        "friction": robot.total_mass * 9.81,
        "normal": robot.total_mass * 9.81,
        "clearance": max(lim.clearance, 1e-3),
        "joint_range": 1.0,
    }
    if problem.zero_dynamics in ("bound", "exact"):
        bound = lim.tau_v if problem.zero_dynamics == "bound" else EXACT_TAU_V_TOL
        violations["tau_v"] = max(0.0, float(np.abs(tau_v).max() - bound))
        scales["tau_v"] = 1.0
    imp = impact_metrics(robot, problem, q, dq)
    if problem.periodic:
        F = imp["impact_impulse"]
        violations["periodicity"] = imp["periodicity_residual"]
        violations["impact"] = max(0.0, MIN_IMPULSE - F[1], abs(F[0]) - lim.mu * F[1])
        violations["liftoff"] = max(0.0, MIN_LIFTOFF_SPEED - imp["liftoff_speed"])
        scales.update(periodicity=1.0, impact=robot.total_mass, liftoff=1.0)
    boundary = max(
        float(np.abs(q[0] - np.array(problem.q_start)).max()),
        float(np.abs(q[-1] - np.array(problem.q_end)).max()),
    )
    return {
        "max_abs_u": np.abs(u).max(axis=0).tolist(),
        "max_abs_u_all": float(np.abs(u).max()),
        "max_abs_dq": float(np.abs(dq).max()),
        "max_friction": float(np.nanmax(friction)),
        "min_fz": float(fz.min()),
        "max_abs_tau_v": float(np.abs(tau_v).max()),
        "min_clearance": float(clear[full].min()) if full.any() else float("nan"),
        "min_clearance_slack": float((clear - need)[interior].min()) if interior.any() else 0.0,
        "joint_range_slack": float(range_slack),
        "boundary_error": boundary,
        "cost_trapezoid": float(np.trapezoid(np.sum(u**2, axis=1), t)),
        **imp,
        "violations": violations,
        "max_violation": float(max(violations[k] / scales[k] for k in violations)),
    }


# ------------------------------------------------------------------------------ Solution
#: How ``Solution.coefficients`` parametrize q: Bernstein polynomials in normalized time.
TIME_BASIS = "bernstein in s = t/T, shape (5, degree+1)"


@dataclass(frozen=True)
class Solution:
    """The result of :func:`solve`: status, timings, cost, metrics and the dense trajectory.

    ``success`` is True only if the optimizer reported convergence and no limit is violated on
    the dense grid (``metrics["max_violation"] <= 1e-6``); ``message`` says why not.
    """

    success: bool
    status: int
    message: str
    iterations: int
    evaluations: dict
    wall_time: float
    cost: float
    metrics: dict
    problem: ClimbProblem
    solver: dict
    coefficients: np.ndarray
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    u: np.ndarray
    tau_v: np.ndarray
    grf: np.ndarray
    robot: str = "rabbit"
    history: list = field(default_factory=list)
    basis: str = TIME_BASIS

    @property
    def polynomial(self) -> Polynomial:
        return Polynomial(self.coefficients, self.problem.duration)

    def to_dict(self) -> dict:
        coefficients = {"basis": self.basis, "bernstein": self.coefficients.tolist()}
        if self.basis == TIME_BASIS:
            coefficients["monomial"] = self.polynomial.monomial().tolist()
        return {
            "format": "rabbit_pin.solution/1",
            "robot": self.robot,
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "wall_time": self.wall_time,
            "cost": self.cost,
            "metrics": self.metrics,
            "problem": self.problem.to_dict(),
            "solver": self.solver,
            "coefficients": coefficients,
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "dq": self.dq.tolist(),
            "ddq": self.ddq.tolist(),
            "u": self.u.tolist(),
            "tau_v": self.tau_v.tolist(),
            "grf": self.grf.tolist(),
            "history": self.history,
        }

    def save(self, path: str | Path) -> Path:
        """Write ``solution.json`` (``path`` may be a directory)."""
        path = Path(path)
        if path.is_dir() or path.suffix != ".json":
            path.mkdir(parents=True, exist_ok=True)
            path = path / "solution.json"
        path.write_text(json.dumps(self.to_dict(), indent=1))
        return path

    @classmethod
    def load(cls, path: str | Path) -> Solution:
        """Read a ``solution.json`` (or the directory holding one)."""
        path = Path(path)
        if path.is_dir():
            path = path / "solution.json"
        try:
            d = json.loads(path.read_text())
        except FileNotFoundError:
            raise SolutionFileError(f"{path}: no such file; expected a solution.json") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise SolutionFileError(f"{path}: not a readable JSON solution ({exc})") from None
        try:
            if d.get("format") != "rabbit_pin.solution/1":
                raise KeyError("format")
            arr = {k: np.array(d[k], dtype=float) for k in ("t", "q", "dq", "ddq", "u", "grf")}
            n = len(arr["t"])
            shapes = {"q": (n, 5), "dq": (n, 5), "ddq": (n, 5), "u": (n, 4), "grf": (n, 2)}
            for k, shape in shapes.items():
                if arr[k].shape != shape:
                    raise ValueError(f"'{k}' has shape {arr[k].shape}, expected {shape}")
            return cls(
                success=bool(d["success"]),
                status=int(d["status"]),
                message=str(d["message"]),
                iterations=int(d["iterations"]),
                evaluations=dict(d["evaluations"]),
                wall_time=float(d["wall_time"]),
                cost=float(d["cost"]),
                metrics=dict(d["metrics"]),
                problem=ClimbProblem.from_dict(d["problem"]),
                solver=dict(d["solver"]),
                coefficients=np.array(d["coefficients"]["bernstein"], dtype=float),
                tau_v=np.array(d["tau_v"], dtype=float),
                robot=str(d.get("robot", "rabbit")),
                history=list(d.get("history", [])),
                basis=str(d["coefficients"].get("basis", TIME_BASIS)),
                **arr,
            )
        except (KeyError, TypeError, ValueError, RabbitPinError) as exc:
            raise SolutionFileError(
                f"{path}: not a rabbit_pin solution (bad or missing field: {exc})"
            ) from None

    def _impact_rows(self) -> list[tuple[str, str, str]]:
        m, per = self.metrics, self.problem.periodic
        if "periodicity_residual" not in m:  # a solution.json from before the impact metrics
            return []
        F = m["impact_impulse"]
        return [
            (
                "periodicity |dq(0) - dq+| [rad/s]",
                f"{m['periodicity_residual']:.2e}",
                "0 (periodic)" if per else "not required",
            ),
            (
                "impact impulse Fx, Fz [N s]; |Fx|/Fz",
                f"{F[0]:.2f}, {F[1]:.2f}; {m['impact_friction']:.3f}",
                f"Fz > 0, <= {self.problem.limits.mu:g}" if per else "not required",
            ),
            (
                "old stance foot lift-off speed [m/s]",
                f"{m['liftoff_speed']:.3f}",
                "> 0" if per else "not required",
            ),
        ]

    def table(self) -> str:
        """Metrics beside the paper's figures, as aligned text."""
        m, lim = self.metrics, self.problem.limits
        rows = [
            ("cost J [N^2 m^2 s]", f"{self.cost:.6g}", "-"),
            (
                "max |u| per joint [N m]",
                " ".join(f"{v:.1f}" for v in m["max_abs_u"]),
                f"<= {lim.torque:g}",
            ),
            ("max |dq| [rad/s]", f"{m['max_abs_dq']:.3f}", f"<= {lim.speed:g}"),
            ("max friction |Fx|/Fz", f"{m['max_friction']:.4f}", "0.69"),
            ("min Fz [N]", f"{m['min_fz']:.2f}", f">= {lim.normal_force:g}"),
            ("max |tau_v| [N m]", f"{m['max_abs_tau_v']:.4g}", "~0"),
            ("min clearance [m]", f"{m['min_clearance']:.4f}", f">= {lim.clearance:g}"),
            ("boundary error [rad]", f"{m['boundary_error']:.2e}", "0"),
            *self._impact_rows(),
            ("max violation (normalized)", f"{m['max_violation']:.2e}", "0"),
            ("iterations / wall time", f"{self.iterations} / {self.wall_time:.2f} s", "-"),
        ]
        w0 = max(len(r[0]) for r in rows)
        w1 = max(len(r[1]) for r in rows)
        head = f"{'metric':<{w0}}  {'this solution':<{w1}}  paper / limit"
        lines = [head, "-" * len(head)]
        lines += [f"{a:<{w0}}  {b:<{w1}}  {c}" for a, b, c in rows]
        return "\n".join(lines)


# ------------------------------------------------------------------------------ initial guess
#: The least-squares stages of the initial guess: which limits each one penalizes.
GUESS_STAGES = (("clearance",), ("clearance", "torque", "friction", "normal", "speed"))
#: RABBIT's weight x leg length [N m] (40 kg, 0.8 m): the initial guess's torque unit.
GUESS_TORQUE_SCALE = 40.0 * 9.81 * 0.8


def torque_unit(tr: Transcription) -> float:
    """The robot's weight x leg length relative to RABBIT's (exactly 1.0 for RABBIT).

    The initial guess's residuals and the cost the optimizer sees are divided by it (the cost
    by its square), so that their fixed weights and tolerances, tuned on RABBIT, mean the same
    on a robot of another size; the optimum and the reported cost are unchanged.
    """
    leg = tr.robot.legs[tr.problem.stance]
    return tr.weight * (leg.femur_length + leg.tibia_length) / GUESS_TORQUE_SCALE


def initial_guess(tr: Transcription, stages: int = 2) -> np.ndarray:
    """Deterministic start: straight line, swing leg bent to clear the stairs, then a
    least-squares fit of tau_v -> 0 with every violated limit as a penalty (and weak torque)."""
    param = tr.param
    nf = param.degree - 1
    z0 = param.straight_line().reshape(5, nf)
    prof = np.sin(np.pi * np.arange(1, nf + 1) / param.degree)

    def worst_clearance(z):
        rows = tr.nonlinear_rows(z.ravel(), jac=False)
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

    G, h, _ = tr.linear_rows()

    def residual(z, jac=False, penalize=("clearance",)):
        rows = tr.nonlinear_rows(z, jac=jac)
        cl = np.isin(rows.kind, penalize)
        lin = (G @ z - h) if "speed" in penalize else np.zeros(0)
        Gp = G if "speed" in penalize else G[:0]
        q, dq, ddq = tr.trajectory(z, tr.grid_basis)
        idd = tr.robot.inverse_dynamics(q, dq, ddq, tr.problem.stance, derivatives=jac)
        qq, qd, qdd = tr.trajectory(z, tr.quad_basis)
        iq = tr.robot.inverse_dynamics(qq, qd, qdd, tr.problem.stance, derivatives=jac)
        relu = np.maximum(rows.values[cl], 0.0)
        r = np.concatenate(
            (
                idd.tau_v / tq,
                30.0 * relu,
                30.0 * np.maximum(lin, 0.0),
                0.03 * (quad_w[:, None] * iq.u).ravel(),
            )
        )
        if not jac:
            return r
        J_tv = _dz(idd.dtau_dq, idd.dtau_dv, idd.dtau_da, tr.grid_basis)[:, 0] / tq
        J_cl = 30.0 * rows.jacobian[cl] * (rows.values[cl] > 0.0)[:, None]
        J_u = _dz(iq.dtau_dq[:, 1:], iq.dtau_dv[:, 1:], iq.dtau_da[:, 1:], tr.quad_basis)
        J_u = 0.03 * (quad_w[:, None, None] * J_u).reshape(-1, len(z))
        J_lin = 30.0 * Gp * (lin > 0.0)[:, None]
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


def _penalty_fit(tr: Transcription, z: np.ndarray, max_nfev: int = 100) -> np.ndarray:
    """Least squares on every violated row at the samples (plus a weak cost term): a point
    near the feasible set, from any start."""
    G, h, _ = tr.linear_rows()
    quad_w = np.sqrt(tr.quad_weights)
    w = 1e-4

    def residual(z, jac=False):
        rows = tr.nonlinear_rows(z, jac=jac)
        lin = G @ z - h
        qq, qd, qdd = tr.trajectory(z, tr.quad_basis)
        iq = tr.robot.inverse_dynamics(qq, qd, qdd, tr.problem.stance, derivatives=jac)
        r = np.concatenate(
            (w * (quad_w[:, None] * iq.u).ravel(), np.maximum(rows.values, 0.0), np.maximum(lin, 0))
        )
        if not jac:
            return r
        J_u = _dz(iq.dtau_dq[:, 1:], iq.dtau_dv[:, 1:], iq.dtau_da[:, 1:], tr.quad_basis)
        J_u = w * (quad_w[:, None, None] * J_u).reshape(-1, len(z))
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


def _sample_violation(tr: Transcription, z: np.ndarray, times: np.ndarray | None = None) -> float:
    rows = tr.nonlinear_rows(z, times, jac=False)
    lin = tr.linear_values(z, times)
    return max(float(rows.values.max()), float(lin.values.max()))


def _slsqp_all_rows(tr: Transcription, z: np.ndarray, maxiter: int = 200):
    """SLSQP with every row at the optimizer's samples (no pruning; the cost scaled by its
    value at the start). Fast for the few coefficients of a step, but fragile far from the
    feasible set: used on near-feasible starts only."""
    G, h, _ = tr.linear_rows()
    cache = _Cache(tr, np.ones(len(tr.nonlinear_rows(z, jac=False).values), dtype=bool))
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
    tr: Transcription, starts: int, first: np.ndarray | None = None, seed: int = 0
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
    dense = tr.dense_times
    z, last = best, best_status
    refined = {"converged": False, "iterations": best_nit, "message": f"SLSQP status {last}"}
    for _ in range(10):  # dense-grid exchange, SLSQP on every row
        if _sample_violation(tr, z, dense) <= FEASIBILITY_TOL:
            refined["converged"] = last == 0
            break
        rows = tr.nonlinear_rows(z, dense, jac=False)
        lin = tr.linear_values(z, dense)
        bad = np.concatenate(
            (
                rows.time[rows.values > 0.1 * FEASIBILITY_TOL],
                lin.time[lin.values > 0.1 * FEASIBILITY_TOL],
            )
        )
        tr.set_times(np.concatenate((tr.times, np.unique(bad))))
        res = _slsqp_all_rows(tr, z)
        refined["iterations"] += int(res.nit)
        refined["message"] = f"SLSQP status {res.status}: {res.message}"
        last = int(res.status)
        if res.status != 0 or not np.isfinite(tr.cost(res.x)):
            break  # the rounds take over from the last point
        z = res.x
    return z, records, refined


# ------------------------------------------------------------------------------ driver
@dataclass
class _Cache:
    """Evaluates rows once per z for fun and jac."""

    tr: Transcription
    mask: np.ndarray | None = None
    z: np.ndarray | None = None
    rows: Rows | None = None
    nfev: int = 0

    def get(self, z: np.ndarray) -> Rows:
        if self.z is None or not np.array_equal(z, self.z):
            self.rows = self.tr.nonlinear_rows(z).select(self.mask)
            self.z = z.copy()
            self.nfev += 1
        return self.rows


#: The solve runs BLAS single-threaded: its matrices are small (tens of columns), so threads
#: only add overhead, slow the solve many-fold when the cores are busy, and make the result
#: depend on the thread count (floating-point summation order).
@threadpool_limits.wrap(limits=1, user_api="blas")
def solve(
    problem: ClimbProblem | None = None,
    robot: Biped | None = None,
    solver: str = "trust-constr",
    derivatives: str = "analytic",
    initial: np.ndarray | None = None,
    max_rounds: int = 6,
    maxiter: int = 2000,
    progress: Callable[[dict], None] | None = None,
    starts: int = 1,
    seed: int = 0,
) -> Solution:
    """Optimize one step.

    Parameters
    ----------
    problem : ClimbProblem, default the paper's climb
    robot : Biped, default RABBIT
    solver : "trust-constr" or "SLSQP"
    derivatives : "analytic" or "fd" (scipy's finite differences; for comparison only)
    initial : z or Bernstein coefficients (5, n+1), optional
        Default: :func:`initial_guess`.
    max_rounds : int
        Rounds of the dense-grid check (see the module docstring).
    maxiter : int
        Iteration limit per round.
    progress : callable(dict), optional
        Called every iteration with ``round``, ``iteration``, ``cost``, ``violation``.
    starts : int
        1: the rounds start from ``initial`` (or :func:`initial_guess`). More: :func:`multistart`
        with that many starts (``initial`` or the guess first, then seeded random ones) picks
        the start, and the rounds certify it.
    seed : int
        Seed of the random starts.

    Returns
    -------
    Solution (check ``success``; a failed solve is returned, not raised).
    """
    problem = ClimbProblem() if problem is None else problem
    robot = load_rabbit() if robot is None else robot
    if solver not in SOLVERS:
        raise InvalidArgumentError(f"solver={solver!r}; expected one of {SOLVERS}")
    if problem.zero_dynamics == "exact":
        from .hzd import solve_exact

        return solve_exact(
            problem, robot, solver, maxiter=min(maxiter, 1000), initial=initial, progress=progress
        )
    if derivatives not in DERIVATIVES:
        raise InvalidArgumentError(f"derivatives={derivatives!r}; expected one of {DERIVATIVES}")
    start = time.perf_counter()
    tr = Transcription(robot, problem)
    if not isinstance(starts, int) or starts < 1:
        raise InvalidArgumentError(f"starts={starts!r}; expected an integer >= 1")
    if initial is None:
        z = None if starts > 1 else initial_guess(tr)
    else:
        z = np.asarray(initial, dtype=float)
        if z.shape == (5, problem.degree + 1):
            z = tr.param.decision(z)
        if z.shape != (tr.size,):
            raise InvalidArgumentError(
                f"initial has shape {np.shape(initial)}; expected ({tr.size},) or "
                f"(5, {problem.degree + 1})"
            )
    start_records: list[dict] = []
    refined = {"converged": False}
    if problem.periodic:
        if starts > 1:
            raise InvalidArgumentError(
                f"starts={starts} with periodic=True: the multi-start does not know the "
                "periodicity rows; expected starts=1"
            )
        check_periodic_ends(robot, problem)
        per = periodic_rows(tr)
        z = project(z, per["A_eq"], per["b_eq"])  # start on the periodicity plane
    if starts > 1:
        z, start_records, refined = multistart(tr, starts, z, seed)
    guess_time = time.perf_counter() - start
    history: list[dict] = []
    total_iter, nfev, njev = 0, 0, 0
    status, message, converged = -1, "not started", False
    dense = tr.dense_times
    rounds = []
    kept: set = set()  # rows that joined a round stay in the later ones
    margins: dict[str, float] = {}  # kind -> normalized tightening of its sampled rows
    if refined["converged"]:  # already a dense-feasible SLSQP optimum: no rounds needed
        max_rounds = 0
        total_iter, converged, status = refined["iterations"], True, 0
        message = f"multi-start refinement, {refined['message']}"
    for rnd in range(max_rounds):
        result, info = _solve_round(
            tr, z, solver, derivatives, maxiter, rnd, progress, history, kept, margins
        )
        z = result.x
        total_iter += int(getattr(result, "nit", 0) or getattr(result, "niter", 0))
        nfev += info["nfev"]
        njev += info["njev"]
        status, message = int(result.status), str(result.message)
        converged = _converged(solver, result)
        rows = tr.nonlinear_rows(z, dense, jac=False)
        lin = tr.linear_values(z, dense)
        bad_t = np.unique(
            np.concatenate(
                (
                    rows.time[rows.values > 0.1 * FEASIBILITY_TOL],
                    lin.time[lin.values > 0.1 * FEASIBILITY_TOL],
                )
            )
        )
        worst = max(float(rows.values.max()), float(lin.values.max()))
        info.update(round=rnd, dense_violation=worst, added_times=len(bad_t), margins=margins)
        rounds.append(info)
        if worst <= FEASIBILITY_TOL or not converged:
            break
        margins = dict(margins)  # each round's info keeps the margins it ran with
        for r in (rows, lin) if rnd >= MARGIN_FROM_ROUND - 1 else ():
            for kind in np.unique(r.kind):
                v = float(r.values[r.kind == kind].max())
                if v > FEASIBILITY_TOL:
                    margins[str(kind)] = max(margins.get(str(kind), 0.0), ROUND_MARGIN + v)
        # add the violated dense times (at most 80 per round, the worst first)
        order = np.argsort([-_worst_at(rows, lin, tt) for tt in bad_t])[:80]
        tr.set_times(np.concatenate((tr.times, bad_t[order])))
    wall = time.perf_counter() - start
    return _make_solution(
        tr,
        z,
        robot,
        solver,
        derivatives,
        converged,
        status,
        message,
        total_iter,
        nfev,
        njev,
        wall,
        guess_time,
        rounds,
        history,
        start_records,
    )


def _worst_at(rows: Rows, lin: Rows, t: float) -> float:
    a = rows.values[rows.time == t]
    b = lin.values[lin.time == t]
    return float(max(a.max(initial=-np.inf), b.max(initial=-np.inf)))


def _converged(solver: str, result) -> bool:
    if solver == "trust-constr":
        return result.status in (1, 2)
    return bool(result.success)


#: Limits that the boundary configuration itself may touch (a straight knee, a foot on its
#: tread): their margin fades to 0 at lift-off and touch-down like the clearance ramp.
_BOUNDARY_KINDS = ("clearance", "joint_range")


def _margins(tr: Transcription, rows: Rows, margins: dict[str, float]) -> np.ndarray:
    """Per-row tightening (normalized) for a round, see ``ROUND_MARGIN``."""
    m = np.array([margins.get(k, 0.0) for k in rows.kind])
    p = tr.problem
    fade = np.clip(
        np.minimum(rows.time, p.duration - rows.time) / (p.limits.clearance_ramp * p.duration),
        0.0,
        1.0,
    )
    return m * np.where(np.isin(rows.kind, _BOUNDARY_KINDS), fade, 1.0)


def _row_keys(rows: Rows, n_times: int, per_sample: bool) -> list[tuple]:
    """Identify rows across rounds: nonlinear rows are laid out sample by sample, linear rows
    block by block (one block of n_times rows per limit)."""
    n = len(rows.values)
    slot = np.arange(n) % (n // n_times) if per_sample else np.arange(n) // n_times
    return [(per_sample, float(t), int(k)) for t, k in zip(rows.time, slot, strict=True)]


def _solve_round(tr, z, solver, derivatives, maxiter, rnd, progress, history, kept, margins):
    rows = tr.nonlinear_rows(z, jac=False)
    thr = np.array([ROW_THRESHOLDS.get(k, np.inf) for k in rows.kind])
    T = tr.problem.duration
    n_times = len(tr.times)
    endpoint = (rows.kind == "clearance") & ((rows.time <= 0.0) | (rows.time >= T))
    keys = _row_keys(rows, n_times, True)
    was_in = np.array([k in kept for k in keys])
    mask = ((rows.values > -thr) | was_in) & ~endpoint  # tau_v: threshold inf, always in
    G, h, lin_info = tr.linear_rows()
    lin_thr = np.array([ROW_THRESHOLDS[k] for k in lin_info.kind])
    lkeys = _row_keys(lin_info, n_times, False)
    lmask = ((G @ z - h) > -lin_thr) | np.array([k in kept for k in lkeys])
    kept.update(k for k, m in zip(keys, mask, strict=True) if m)
    kept.update(k for k, m in zip(lkeys, lmask, strict=True) if m)
    margin = _margins(tr, rows.select(mask), margins)
    h = h - _margins(tr, lin_info, margins)
    cache = _Cache(tr, mask)
    fd = derivatives == "fd"
    counts = {"nfev": 0, "njev": 0}

    cost_unit = torque_unit(tr) ** 2  # 1.0 for RABBIT

    def fun(x):
        counts["nfev"] += 1
        return tr.cost(x) / cost_unit

    def grad(x):
        counts["njev"] += 1
        return tr.cost(x, gradient=True)[1] / cost_unit

    def hess(x):
        return tr.cost_gauss_newton(x) / cost_unit

    def cons(x):
        return cache.get(x).values

    def cons_jac(x):
        return cache.get(x).jacobian

    collocation = tr.problem.zero_dynamics == "collocation"
    per = periodic_rows(tr) if tr.problem.periodic else None
    it = {"n": 0}

    def record(x, viol, cost=None):
        it["n"] += 1
        cost = tr.cost(x) if cost is None else float(cost)
        entry = {"round": rnd, "iteration": it["n"], "cost": cost, "violation": viol}
        history.append(entry)
        if progress is not None:
            progress(entry)

    if solver == "trust-constr":
        constraints = []
        if mask.any():
            constraints.append(
                NonlinearConstraint(
                    cons,
                    -np.inf,
                    -margin,
                    jac="2-point" if fd else cons_jac,
                    hess=BFGS() if fd else CONSTRAINT_HESS,
                )
            )
        if lmask.any():
            constraints.append(LinearConstraint(G[lmask], -np.inf, h[lmask]))
        if per is not None:
            constraints.append(LinearConstraint(per["A_eq"], per["b_eq"], per["b_eq"]))
            constraints.append(LinearConstraint(per["G"], -np.inf, per["h"]))
        if collocation:
            constraints.append(
                NonlinearConstraint(
                    lambda x: tr.collocation_rows(x, jac=False)[0],
                    0.0,
                    0.0,
                    jac="2-point" if fd else (lambda x: tr.collocation_rows(x)[1]),
                    hess=BFGS(),
                )
            )

        def callback(intermediate_result):
            r = intermediate_result
            record(r.x, float(r.constr_violation), r.fun * cost_unit)

        result = minimize(
            fun,
            z,
            method="trust-constr",
            jac="2-point" if fd else grad,
            hess=BFGS() if fd else hess,
            constraints=constraints,
            callback=callback,
            options={
                "maxiter": maxiter,
                "gtol": GTOL,
                "xtol": XTOL,
                "barrier_tol": BARRIER_TOL,
                "verbose": VERBOSE,
                # Sparse constraint Jacobians make trust-constr factorize its KKT system with a
                # sparse LU (the slack block is diagonal) instead of a dense QR of the
                # rows x (variables + slacks) matrix, which grows as rows^3.
                "sparse_jacobian": True,
            },
        )
    else:
        constraints = []
        if mask.any():
            constraints.append(
                {
                    "type": "ineq",
                    "fun": lambda x: -cons(x) - margin,
                    **({} if fd else {"jac": lambda x: -cons_jac(x)}),
                }
            )
        if lmask.any():
            Gm, hm = G[lmask], h[lmask]
            constraints.append({"type": "ineq", "fun": lambda x: hm - Gm @ x, "jac": lambda x: -Gm})
        if per is not None:
            Ae, be, Gp, hp = per["A_eq"], per["b_eq"], per["G"], per["h"]
            constraints.append({"type": "eq", "fun": lambda x: Ae @ x - be, "jac": lambda x: Ae})
            constraints.append({"type": "ineq", "fun": lambda x: hp - Gp @ x, "jac": lambda x: -Gp})
        if collocation:
            constraints.append(
                {
                    "type": "eq",
                    "fun": lambda x: tr.collocation_rows(x, False)[0],
                    **({} if fd else {"jac": lambda x: tr.collocation_rows(x)[1]}),
                }
            )

        def callback(xk):
            viol = float(max(0.0, cons(xk).max(initial=0.0)))
            record(xk, viol)

        # SLSQP is sensitive to scaling: its cost is divided by the start's, so that J and the
        # normalized constraint rows are of order 1 (the reported cost is not scaled).
        scale = max(tr.cost(z), 1.0)
        result = minimize(
            lambda x: fun(x) / scale,
            z,
            method="SLSQP",
            jac=None if fd else (lambda x: grad(x) / scale),
            constraints=constraints,
            callback=callback,
            options={"maxiter": maxiter, "ftol": SLSQP_FTOL},
        )
    info = {
        "nfev": counts["nfev"] + cache.nfev,
        "njev": counts["njev"],
        "nonlinear_rows": int(mask.sum()),
        "linear_rows": int(lmask.sum()),
        "grid_times": len(tr.times),
        "iterations": int(getattr(result, "nit", 0)),
        "status": int(result.status),
        "message": str(result.message),
    }
    return result, info


def verdict(converged: bool, feasible: bool, status: int, message: str, met: dict, where=""):
    """A solution's message: converged and feasible, not converged (why), or converged but
    violating a limit on the dense grid (which, by how much)."""
    if converged and feasible:
        return f"converged: {message}"
    if not converged:
        return f"optimizer did not converge (status {status}): {message}"
    worst = max(met["violations"], key=lambda k: met["violations"][k])
    return (
        f"converged at the samples but a limit is violated on the dense grid{where}: {worst} by "
        f"{met['violations'][worst]:.3g}"
    )


def _make_solution(
    tr,
    z,
    robot,
    solver,
    derivatives,
    converged,
    status,
    message,
    iterations,
    nfev,
    njev,
    wall,
    guess_time,
    rounds,
    history,
    start_records=(),
) -> Solution:
    p = tr.problem
    t = tr.dense_times
    poly = tr.param.polynomial(z)
    q, dq, ddq = poly.evaluate(t)
    q[0], q[-1] = np.array(p.q_start), np.array(p.q_end)  # exact ends (Bernstein)
    idd = robot.inverse_dynamics(q, dq, ddq, p.stance)
    met = metrics(robot, p, t, q, dq, ddq)
    met["cost_quadrature"] = tr.cost(z)
    feasible = met["max_violation"] <= FEASIBILITY_TOL
    msg = verdict(converged, feasible, status, message, met, f" after {len(rounds)} rounds")
    return Solution(
        success=bool(converged and feasible),
        status=status,
        message=msg,
        iterations=iterations,
        evaluations={"nfev": nfev, "njev": njev},
        wall_time=wall,
        cost=met["cost_quadrature"],
        metrics=met,
        problem=p,
        solver={
            "method": solver,
            "derivatives": derivatives,
            "hessian": _hessian_name(solver, derivatives),
            "initial_guess_time": guess_time,
            "starts": list(start_records),
            "rounds": rounds,
            "quadrature": f"Gauss-Legendre, {p.quadrature} nodes",
        },
        coefficients=poly.coefficients,
        t=t,
        q=q,
        dq=dq,
        ddq=ddq,
        u=idd.u,
        tau_v=idd.tau_v,
        grf=idd.grf,
        robot=robot.model.name,
        history=history,
    )
