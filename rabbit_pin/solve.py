"""Solve a :class:`~rabbit_pin.problem.ClimbProblem`: one driver for every formulation.

Driver. ``scipy.optimize.minimize(method="trust-constr")`` (or ``"SLSQP"``, the
variable-metric SQP family the paper used) with the analytic gradient and constraint Jacobians
of the problem's formulation (:mod:`rabbit_pin.formulations`). trust-constr's Hessian model is
the Gauss-Newton matrix of the cost, 2 sum w (du/dx)^T (du/dx), with the constraints
linearized (their curvature left out; a BFGS update of it stalled at tiny trust radii); with
``derivatives="fd"`` it falls back to BFGS, and SLSQP keeps its own BFGS. trust-constr slows
steeply with the number of inequality rows, so a round passes it only the path rows that are
near their limit at the round's start (``ROW_THRESHOLDS``; every tau_v row always); after each
round every row is checked on the dense grid (``dense_factor`` times finer) and the points where
one is violated join the optimizer's grid for the next round, warm-started; rows that joined a
round stay in the later ones; from the third round on, a kind of limit still violated between
samples is enforced at the samples that much (plus 0.1 %, ``ROUND_MARGIN``) inside its limit,
so the overshoot stays inside it (faded to 0 at lift-off and touch-down for clearance and joint
ranges). A solution is a success only if the optimizer converged *and* no limit is violated on
the dense grid.

Starts: the time polynomial starts from :func:`~rabbit_pin.guess.initial_guess` (or the best of
:func:`~rabbit_pin.guess.multistart`); a formulation with a ``seed_problem`` (the phase
formulation) starts from the solution of that problem, fitted.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import numpy as np
from threadpoolctl import threadpool_limits

from .errors import InvalidArgumentError
from .formulations import Formulation, formulation_for
from .guess import DEFAULT_STARTS, initial_guess, multistart, start_points, torque_unit
from .limits import DenseCheck, Rows, dense_check
from .model import Biped, load_rabbit
from .problem import ClimbProblem
from .scipy_adapters import CERTIFY_ATTEMPTS, SOLVERS, RoundSetup, hessian_name, run_round
from .solution import FEASIBILITY_TOL, Solution, metrics, verdict

DERIVATIVES = ("analytic", "fd")
#: A path row joins a round when its normalized value exceeds -threshold (kind -> threshold;
#: a kind not listed, e.g. tau_v, is always in).
ROW_THRESHOLDS = {
    "torque": 0.3,
    "friction": 0.25,
    "normal": 0.3,
    "clearance": 3.0,
    "speed": 0.3,
    "joint_range": 0.1,
}
#: After a round that left a kind of limit violated on the dense grid by v (normalized), the
#: sampled rows of that kind are enforced ROUND_MARGIN + v inside their limit, so the smooth
#: overshoot between samples stays inside it.
ROUND_MARGIN = 1e-3
#: Rounds before this one only add the violated points (exchange); from it on, margins as well.
MARGIN_FROM_ROUND = 2
#: At most this many violated dense points join the grid per round (the worst first).
MAX_ADDED_POINTS = 80
#: Dense-grid exchanges of a trust-constr certification that converged between samples only.
CERTIFY_EXCHANGES = 3
#: Limits that the boundary configuration itself may touch (a straight knee, a foot on its
#: tread): their margin fades to 0 at lift-off and touch-down like the clearance ramp.
BOUNDARY_KINDS = ("clearance", "joint_range")


def _check_arguments(solver, derivatives, starts, seed, max_rounds, maxiter, workers) -> None:
    if solver not in SOLVERS:
        raise InvalidArgumentError(f"solver={solver!r}; expected one of {tuple(SOLVERS)}")
    if derivatives not in DERIVATIVES:
        raise InvalidArgumentError(f"derivatives={derivatives!r}; expected one of {DERIVATIVES}")
    for name, value, low in (
        ("starts", starts, 1),
        ("max_rounds", max_rounds, 1),
        ("maxiter", maxiter, 1),
        ("seed", seed, 0),
        ("workers", workers, 1),
    ):
        if value is None and name in ("starts", "workers"):
            continue
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise InvalidArgumentError(f"{name}={value!r}; expected an integer >= {low}")


def _project(form: Formulation, x: np.ndarray) -> np.ndarray:
    """The nearest x on the formulation's linear equalities (a periodic step's plane)."""
    lin_eq = form.linear_equalities()
    if lin_eq is None:
        return x
    A, b = lin_eq
    return x - np.linalg.lstsq(A, A @ x - b, rcond=None)[0]


def _start(form, problem, robot, initial, starts, seed, maxiter, workers):
    """The first x, the multi-start's records and its best start (None: none converged, or
    a single start), and what the seed solve of a seeded formulation reported."""
    records: list[dict] = []
    seed_info: dict = {}
    x = None
    if initial is not None:
        x = np.asarray(form.decision(np.asarray(initial, dtype=float)), dtype=float)
        if x.shape != (form.size,):
            raise InvalidArgumentError(
                f"initial has shape {np.shape(initial)}; expected ({form.size},)"
                + (f" or (5, {problem.degree + 1})" if form.affine_kinds else "")
            )
    if hasattr(form, "seed_problem"):
        if x is not None:
            return x, records, None, seed_info
        seed_sol = solve(
            form.seed_problem(),
            robot,
            solver="SLSQP",
            starts=starts,
            seed=seed,
            maxiter=maxiter,
            workers=workers,
        )
        seed_info = {"seed_cost": seed_sol.cost, "seed_success": seed_sol.success}
        records = seed_sol.solver.get("starts", [])
        if not seed_sol.success:  # no motion to start from: end now, saying why
            seed_info["seed_message"] = seed_sol.message
            x = form.straight_line(float(seed_sol.dq[0] @ form.c))
            return x, records, None, seed_info
        return form.fit(seed_sol.t, seed_sol.q, seed_sol.dq), records, None, seed_info
    if starts == 1 or form.equalities(form.straight_line(), jac=False) is not None:
        # one start (or nonlinear equalities, which the multi-start does not carry)
        x = initial_guess(form) if x is None else x
        return _project(form, x), records, None, seed_info
    count = DEFAULT_STARTS if starts is None else starts
    points = [_project(form, z) for z in start_points(form, count, seed, x)]
    best, records = multistart(form, points, workers)
    if best is None:  # no start converged: the least-squares guess as one more start
        guess = _project(form, initial_guess(form) if x is None else x)
        best, more = multistart(form, [guess], 1)
        records += [{**r, "start": len(records)} for r in more]
        if best is None:  # and if it fails too, the rounds from it
            return guess, records, None, seed_info
        best["start"] = len(records) - 1
    form.set_grid(best["grid"])
    return best["z"], records, best, seed_info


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
    starts: int | None = None,
    seed: int = 0,
    workers: int | None = None,
) -> Solution:
    """Optimize one step.

    Parameters
    ----------
    problem : ClimbProblem, default the paper's climb
    robot : Biped, default RABBIT
    solver : "trust-constr" or "SLSQP"
    derivatives : "analytic" or "fd" (scipy's finite differences; for comparison only)
    initial : x, or Bernstein coefficients (5, n+1) of a time polynomial, optional
        Default: :func:`~rabbit_pin.guess.initial_guess` (the phase formulation: the
        time-polynomial solution of the same step, fitted).
    max_rounds : int
        Rounds of the dense-grid check (see the module docstring).
    maxiter : int
        Iteration limit per round.
    progress : callable(dict), optional
        Called every iteration with ``round``, ``iteration``, ``cost``, ``violation``.
    starts : int, optional
        None (default): :data:`~rabbit_pin.guess.DEFAULT_STARTS` deterministic starts (and
        ``initial``, if given) of :func:`~rabbit_pin.guess.multistart`; N: N starts; 1: a
        single start (``initial`` or :func:`~rabbit_pin.guess.initial_guess`) through the
        rounds. The phase formulation passes them to its seed solve.
    seed : int
        Seed of the random starts (those beyond the deterministic ones).
    workers : int, optional
        Processes for the starts (default: one per start, at most the machine's cores). The
        result does not depend on it.

    Returns
    -------
    Solution (check ``success``; a failed solve is returned, not raised).
    """
    problem = ClimbProblem() if problem is None else problem
    robot = load_rabbit() if robot is None else robot
    _check_arguments(solver, derivatives, starts, seed, max_rounds, maxiter, workers)
    if derivatives == "fd":  # finite differences are for comparison: one start, the rounds
        starts = 1
    start = time.perf_counter()
    form = formulation_for(robot, problem)
    workers = workers or os.cpu_count() or 1
    x, records, best, seed_info = _start(
        form, problem, robot, initial, starts, seed, maxiter, workers
    )
    guess_time = time.perf_counter() - start
    run = _Rounds(form, solver, derivatives, maxiter, progress)
    if "seed_message" in seed_info:
        run.message = (
            f"its seed, the time-polynomial solve of the same step ("
            f"{'periodic, ' if problem.periodic else ''}|tau_v| <= {problem.limits.tau_v:g} N m "
            f"at the samples), failed: {seed_info['seed_message']}"
        )
    elif best is not None:  # the multi-start's best: SLSQP converged, feasible on the dense grid
        run.iterations, run.converged, run.status = best["iterations"], True, 0
        run.message = (
            f"multi-start: start {best['start']} of {len(records)}, SLSQP converged and "
            "feasible on the dense grid"
        )
        if solver == "trust-constr":
            x = run.certify(x)
    elif solver == "trust-constr" and seed_info:  # the phase formulation: find, then certify
        finder = _Rounds(form, "SLSQP", derivatives, maxiter, progress)
        x = finder.rounds(x, max_rounds)
        run.adopt(finder)
        if finder.converged and dense_check(form, x, FEASIBILITY_TOL).worst <= FEASIBILITY_TOL:
            x = run.certify(x)
    else:  # one start through the rounds
        x = run.rounds(x, max_rounds)
    return _make_solution(
        form,
        x,
        robot,
        solver,
        derivatives,
        run,
        time.perf_counter() - start,
        guess_time,
        records,
        seed_info,
    )


class _Rounds:
    """The rounds of one solve: optimizer runs on a growing grid, see the module docstring."""

    def __init__(self, form: Formulation, solver, derivatives, maxiter, progress) -> None:
        self.form, self.solver, self.derivatives = form, solver, derivatives
        self.maxiter, self.progress = maxiter, progress
        self.history: list[dict] = []
        self.records: list[dict] = []
        self.iterations, self.nfev, self.njev = 0, 0, 0
        self.status, self.message, self.converged = -1, "not started", False
        self.kept: set = set()  # rows that joined a round stay in the later ones
        self.margins: dict[str, float] = {}  # kind -> normalized tightening of its rows

    def rounds(self, x: np.ndarray, max_rounds: int) -> np.ndarray:
        """The rounds from x (see the module docstring)."""
        form = self.form
        for rnd in range(max_rounds):
            result, info, self.converged = run_round(self._setup(x, rnd))
            x = result.x
            self.iterations += int(getattr(result, "nit", 0) or getattr(result, "niter", 0))
            self.nfev += info["nfev"]
            self.njev += info["njev"]
            self.status, self.message = int(result.status), str(result.message)
            check = dense_check(form, x, FEASIBILITY_TOL)
            info.update(
                round=rnd,
                dense_violation=check.worst,
                added_times=len(check.bad_points),
                margins=self.margins,
            )
            self.records.append(info)
            if check.worst <= FEASIBILITY_TOL and self.converged:
                break
            if not self.converged:
                break
            self._tighten(check, rnd)
            order = np.argsort([-check.worst_at(p) for p in check.bad_points])
            form.set_grid(np.concatenate((form.grid, check.bad_points[order[:MAX_ADDED_POINTS]])))
        return x

    def adopt(self, other: _Rounds) -> None:
        """Take over another run's counts, records and verdict (a finder before a certifier)."""
        self.iterations, self.nfev, self.njev = other.iterations, other.nfev, other.njev
        self.records, self.history = list(other.records), list(other.history)
        self.status, self.message, self.converged = other.status, other.message, other.converged

    def certify(self, x: np.ndarray) -> np.ndarray:
        """trust-constr from x, an SLSQP optimum feasible on the dense grid, on its grid: the
        reported optimum is the one trust-constr converged to (and feasible on the dense grid).
        Tries :data:`~rabbit_pin.scipy_adapters.CERTIFY` options, then the more forgiving
        ``CERTIFY_FALLBACK``; if neither converges the solve fails, saying so, and the SLSQP
        optimum is what is saved."""
        found = f"SLSQP's optimum J = {self.form.cost(x):.6g} ({self.message})"
        tried = []
        start_grid = self.form.grid
        for options in CERTIFY_ATTEMPTS:
            x_try = x
            self.form.set_grid(start_grid)
            for _ in range(CERTIFY_EXCHANGES):  # converged but violated between samples
                result, converged, check = self._certify_once(x_try, options)
                if converged and check.worst <= FEASIBILITY_TOL:
                    self.status, self.converged = int(result.status), True
                    J0, J = self.form.cost(x), self.form.cost(result.x)
                    what = (
                        f"certified {found}"
                        if abs(J - J0) <= 1e-6 * max(abs(J0), 1.0)
                        else f"started at {found}, converged to J = {J:.6g}"
                    )
                    self.message = f"trust-constr {what}: {result.message}"
                    return result.x
                if not converged:
                    break
                self.form.set_grid(np.concatenate((self.form.grid, check.bad_points)))
                x_try = result.x
            tried.append(
                f"{result.message} after {result.nit} iterations"
                + ("" if not converged else f", violated on the dense grid by {check.worst:.2g}")
            )
        self.converged, self.status = False, int(result.status)
        self.message = f"trust-constr did not certify {found}: " + "; ".join(tried)
        return x

    def _certify_once(self, x: np.ndarray, options: dict):
        setup = self._setup(x, len(self.records))
        setup.options = dict(options)
        setup.maxiter = min(self.maxiter, options["maxiter"])
        result, info, converged = run_round(setup)
        check = dense_check(self.form, result.x, FEASIBILITY_TOL)
        info.update(
            round=len(self.records),
            dense_violation=check.worst,
            certify=True,
            added_times=len(check.bad_points),
            margins={},
        )
        self.records.append(info)
        self.iterations += int(result.nit)
        self.nfev += info["nfev"]
        self.njev += info["njev"]
        return result, converged, check

    def _tighten(self, check: DenseCheck, rnd: int) -> None:
        self.margins = dict(self.margins)  # each round's info keeps the margins it ran with
        for r in (check.rows, check.linear) if rnd >= MARGIN_FROM_ROUND - 1 else ():
            for kind in np.unique(r.kind):
                v = float(r.values[r.kind == kind].max())
                if v > FEASIBILITY_TOL:
                    k = str(kind)
                    self.margins[k] = max(self.margins.get(k, 0.0), ROUND_MARGIN + v)

    def _fade(self, rows: Rows) -> np.ndarray:
        """Per-row tightening (normalized) for a round, see ``ROUND_MARGIN``."""
        m = np.array([self.margins.get(k, 0.0) for k in rows.kind])
        form = self.form
        end = form.end
        ramp = form.problem.limits.clearance_ramp * end
        fade = np.clip(np.minimum(rows.point, end - rows.point) / ramp, 0.0, 1.0)
        return m * np.where(np.isin(rows.kind, BOUNDARY_KINDS), fade, 1.0)

    def _keys(self, rows: Rows, linear: bool) -> list[tuple]:
        return [(linear, float(p), int(k)) for p, k in zip(rows.point, rows.slot, strict=True)]

    def _setup(self, x: np.ndarray, rnd: int) -> RoundSetup:
        form = self.form
        rows = form.path_rows(x, jac=False)
        thr = np.array([ROW_THRESHOLDS.get(k, np.inf) for k in rows.kind])
        endpoint = (rows.kind == "clearance") & ((rows.point <= 0.0) | (rows.point >= form.end))
        keys = self._keys(rows, False)
        was_in = np.array([k in self.kept for k in keys], dtype=bool)
        mask = ((rows.values > -thr) | was_in) & ~endpoint  # tau_v: threshold inf, always in
        G, h, lin_info = form.linear_path_rows()
        lin_thr = np.array([ROW_THRESHOLDS[k] for k in lin_info.kind])
        lkeys = self._keys(lin_info, True)
        lmask = ((G @ x - h) > -lin_thr) | np.array([k in self.kept for k in lkeys], dtype=bool)
        self.kept.update(k for k, m in zip(keys, mask, strict=True) if m)
        self.kept.update(k for k, m in zip(lkeys, lmask, strict=True) if m)
        return RoundSetup(
            form=form,
            x=x,
            solver=self.solver,
            fd=self.derivatives == "fd",
            maxiter=self.maxiter,
            mask=mask,
            margin=self._fade(rows.select(mask)),
            G=G[lmask],
            h=(h - self._fade(lin_info))[lmask],
            cost_unit=torque_unit(form) ** 2,
            record=self._recorder(rnd),
        )

    def _recorder(self, rnd: int) -> Callable:
        count = {"n": 0}

        def record(x, violation, cost=None):
            count["n"] += 1
            cost = self.form.cost(x) if cost is None else float(cost)
            entry = {"round": rnd, "iteration": count["n"], "cost": cost, "violation": violation}
            self.history.append(entry)
            if self.progress is not None:
                self.progress(entry)

        return record


def _make_solution(
    form, x, robot, solver, derivatives, run, wall, guess_time, records, seed_info
) -> Solution:
    p = form.problem
    s = form.motion(x, form.dense_grid)
    idd = robot.inverse_dynamics(s.q, s.dq, s.ddq, p.stance)
    met = metrics(robot, p, s.t, s.q, s.dq, s.ddq, form.extra_metrics(x))
    met["cost_quadrature"] = form.cost(x)
    feasible = met["max_violation"] <= FEASIBILITY_TOL
    where = f" after {len(run.records)} rounds"
    msg = verdict(run.converged, feasible, run.status, run.message, met, where)
    return Solution(
        success=bool(run.converged and feasible),
        status=run.status,
        message=msg,
        iterations=run.iterations,
        evaluations={"nfev": run.nfev, "njev": run.njev},
        wall_time=wall,
        cost=met["cost_quadrature"],
        metrics=met,
        problem=p,
        solver={
            "method": solver,
            "derivatives": derivatives,
            "hessian": hessian_name(solver, derivatives),
            "initial_guess_time": guess_time,
            "starts": list(records),
            "rounds": run.records,
            **form.info(x),
            **seed_info,
        },
        coefficients=form.coefficients(x),
        t=s.t,
        q=s.q,
        dq=s.dq,
        ddq=s.ddq,
        u=idd.u,
        tau_v=idd.tau_v,
        grf=idd.grf,
        robot=robot.model.name,
        history=run.history,
        basis=form.basis_description,
    )
