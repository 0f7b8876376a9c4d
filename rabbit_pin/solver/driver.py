"""Solve a :class:`~rabbit_pin.problem.ClimbProblem`: one driver for every formulation.

Solvers (:data:`~.adapters.SOLVERS`). ``"sqp"`` (default): this package's trust-region SQP
(:mod:`.sqp`: DAQP's QPs, the cost's Gauss-Newton Hessian then damped BFGS of the Lagrangian,
an l1 merit with second-order corrections). ``"trust-constr"``: scipy's trust-region interior
point, with the Gauss-Newton matrix of the cost, 2 sum w (du/dx)^T (du/dx), and the constraints
linearized (their curvature left out; a BFGS update of it stalled at tiny trust radii).
``"SLSQP"``: scipy's variable-metric SQP (the family the paper used), its own BFGS. With
``derivatives="fd"`` scipy's solvers take finite differences and BFGS. A round passes the
optimizer only the path rows that are near their limit at the round's start
(``ROW_THRESHOLDS``; every tau_v row always); after each round every row is checked on the dense
grid (``dense_factor`` times finer) and the points where one is violated join the optimizer's
grid for the next round, warm-started; rows that joined a round stay in the later ones; from the
third round on, a kind of limit still violated between samples is enforced at the samples that
much (plus 0.1 %, ``ROUND_MARGIN``) inside its limit, so the overshoot stays inside it (faded to
0 at lift-off and touch-down for clearance and joint ranges). A solution is a success only if
the optimizer converged *and* no limit is violated on the dense grid; its first-order optimality
on the dense grid (KKT, :func:`~.sqp.kkt_check`) is measured and reported either way.

Strategy (default). The time polynomial's starts (deterministic bent straight lines,
:func:`~.starts.start_points`) are each solved by SLSQP on the rows near their limit with row
and dense-grid exchange (:func:`~.starts.local_solve`), in parallel; the cheapest feasible one
is certified by the solver (the trust-region SQP, or trust-constr kept strictly feasible) from
it (:meth:`~.rounds.Rounds.certify`); the rounds above run only if no start converges (from the
least-squares guess :func:`~.starts.initial_guess`) or the certificate fails. ``sqp_first=False``
runs the rounds from one start instead. A formulation with a ``seed_problem`` (the phase
formulation) starts from the solution of that problem, fitted.

Energy costs (``problem.cost`` "work", "electrical", "cot"): the torque optimum of the same
problem by this strategy, then a continuation in their smoothing from it (:mod:`.continuation`).

Warm start. ``initial`` may be a :class:`~rabbit_pin.Solution` of a neighbouring problem (other
stairs, duration or limits; the same formulation and degree): the re-solve starts from its
optimum on its grid (the dense-grid points that joined it, scaled to the new duration), with no
multi-start, by the trust-region SQP's rounds (:func:`warm_solve`); if that fails, the cold
solve runs and the message says so. :class:`Planner` chains such re-solves over a family.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable

import numpy as np
from threadpoolctl import threadpool_limits

from ..arguments import flag, instance, integer, numbers_of
from ..errors import InvalidArgumentError
from ..feasibility import check_feasible
from ..formulations import Formulation, formulation_for
from ..model import Biped, load_rabbit
from ..problem import ClimbProblem
from ..processes import check_workers
from ..solution import FEASIBILITY_TOL, Solution
from .adapters import CERTIFIERS, SOLVERS
from .continuation import continue_cost
from .dense import dense_check
from .outcome import dense_report, make_solution
from .rounds import Rounds
from .starts import START_MAXITER, default_starts, initial_guess, multistart, start_points
from .warm import warm_solve

DERIVATIVES = ("analytic", "fd")
#: ``Solution.status`` of a feasible optimum its certificate could not confirm (then reported).
NOT_CERTIFIED = 3
#: The most starts a multi-start takes (each a local solve of seconds; built at once).
MAX_STARTS = 1000


def _check_arguments(
    problem,
    robot,
    solver,
    derivatives,
    initial,
    max_rounds,
    maxiter,
    progress,
    starts,
    seed,
    workers,
    sqp_first,
    fallback,
) -> tuple[ClimbProblem, Biped]:
    """:func:`solve`'s arguments, before any work: the problem and robot (default the paper's
    climb and RABBIT), if the problem is one some motion can satisfy (:func:`check_feasible`)."""
    if problem is not None:
        instance("problem", problem, ClimbProblem, "a rabbit_pin.ClimbProblem or None")
    if robot is not None:
        instance("robot", robot, Biped, "a rabbit_pin.Biped (rabbit_pin.load_biped) or None")
    if progress is not None and not callable(progress):
        raise TypeError(f"progress={progress!r}; expected a callable(dict) or None")
    if initial is not None and not isinstance(initial, Solution):
        numbers_of("initial", initial)
    flag("sqp_first", sqp_first)
    flag("fallback", fallback)
    if not sqp_first and starts != 1:
        raise InvalidArgumentError(
            f"sqp_first=False runs the solver's rounds from one start; got starts={starts!r} "
            "(expected starts=1)"
        )
    if solver not in SOLVERS:
        raise InvalidArgumentError(f"solver={solver!r}; expected one of {tuple(SOLVERS)}")
    if derivatives not in DERIVATIVES:
        raise InvalidArgumentError(f"derivatives={derivatives!r}; expected one of {DERIVATIVES}")
    if starts is not None:
        integer("starts", starts, 1, MAX_STARTS, "each start is a local solve of seconds")
    integer("max_rounds", max_rounds, 1)
    integer("maxiter", maxiter, 1)
    integer("seed", seed, 0)
    check_workers(workers)
    problem = ClimbProblem() if problem is None else problem
    robot = load_rabbit() if robot is None else robot
    check_feasible(problem, robot)
    return problem, robot


def _project(form: Formulation, x: np.ndarray) -> np.ndarray:
    """The nearest x on the formulation's linear equalities (a periodic step's plane)."""
    lin_eq = form.linear_equalities()
    if lin_eq is None:
        return x
    A, b = lin_eq
    return x - np.linalg.lstsq(A, A @ x - b, rcond=None)[0]


def _start(
    form,
    problem,
    robot,
    initial,
    starts,
    seed,
    maxiter,
    workers,
    sqp_first=True,
    fallback=True,
    early=None,
):
    """The first x, the multi-start's records and its best start (None: none converged, or
    a single start), and what the seed solve of a seeded formulation reported. ``early``
    (an :class:`_EarlyCertificate`, optional) certifies the first feasible start while the
    others run."""
    records: list[dict] = []
    seed_info: dict = {}
    x = None
    if initial is not None:
        x = np.asarray(initial, dtype=float)
        if x.shape != (form.size,):  # Bernstein coefficients (or a wrong shape, refused below)
            try:
                x = np.asarray(form.decision(x), dtype=float)
            except (IndexError, ValueError):
                x = np.zeros(0)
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
            sqp_first=sqp_first,
        )
        seed_info = {"seed_cost": seed_sol.cost, "seed_success": seed_sol.success}
        records = seed_sol.solver.get("starts", [])
        if not seed_sol.success:  # no motion to start from: end now, saying why
            seed_info["seed_message"] = seed_sol.message
            x = form.straight_line(float(seed_sol.dq[0] @ form.c))
            return x, records, None, seed_info
        x = form.fit(seed_sol.t, seed_sol.q, seed_sol.dq, problem=seed_sol.problem)
        return x, records, None, seed_info
    if not sqp_first or (form.has_equalities() and not form.multistart_rows):
        # the solver's own rounds from one start (nonlinear equalities: the multi-start's
        # local solve does not carry them)
        x = initial_guess(form) if x is None else x
        return _project(form, x), records, None, seed_info
    if starts == 1 and x is not None:  # the given start alone
        points = [x]
    else:
        points = start_points(form, default_starts(form) if starts is None else starts, seed, x)
    points = [_project(form, z) for z in points]
    hook = None if early is None else (lambda r: early(r, len(points)))
    cap = min(maxiter, START_MAXITER)
    best, records = multistart(form, points, workers, hook, cap)
    if best is None and not fallback:
        return points[0], records, None, seed_info
    if best is None:  # no start converged: the least-squares guess as one more start
        guess = _project(form, initial_guess(form))
        best, more = multistart(form, [guess], 1, None, cap)
        k = _start_count(records)
        records += [{**r, "start": k} for r in more]
        if best is None:  # and if it fails too, the rounds from it
            return guess, records, None, seed_info
        best["start"] = k
    form.set_grid(best["grid"])
    return best["z"], records, best, seed_info


#: The solve runs BLAS single-threaded: its matrices are small (tens of columns), so threads
#: only add overhead, slow the solve many-fold when the cores are busy, and make the result
#: depend on the thread count (floating-point summation order).
@threadpool_limits.wrap(limits=1, user_api="blas")
def solve(
    problem: ClimbProblem | None = None,
    robot: Biped | None = None,
    solver: str = "sqp",
    derivatives: str = "analytic",
    initial: np.ndarray | None = None,
    max_rounds: int = 6,
    maxiter: int = 2000,
    progress: Callable[[dict], None] | None = None,
    starts: int | None = None,
    seed: int = 0,
    workers: int | None = None,
    sqp_first: bool = True,
    fallback: bool = True,
) -> Solution:
    """Optimize one step.

    Parameters
    ----------
    problem : ClimbProblem, default the paper's climb
    robot : Biped, default RABBIT
    solver : "sqp" (the trust-region SQP), "trust-constr" or "SLSQP"
    derivatives : "analytic" or "fd" (scipy's finite differences; for comparison only)
    initial : Solution, x, or Bernstein coefficients (5, n+1) of a time polynomial, optional
        A neighbour's :class:`~rabbit_pin.Solution`: a warm re-solve (the module docstring).
    max_rounds : int
        Rounds of the dense-grid check (see the module docstring).
    maxiter : int
        Iteration limit per round.
    progress : callable(dict), optional
        Called every iteration with ``round``, ``iteration``, ``cost``, ``violation``.
    starts : int, optional
        None (default): :data:`~rabbit_pin.solver.starts.DEFAULT_STARTS` deterministic starts (and
        ``initial``, if given) of :func:`~rabbit_pin.solver.starts.multistart`; N: N starts (1: the
        first deterministic start, or ``initial`` alone). If none converges, the
        least-squares guess :func:`~rabbit_pin.solver.starts.initial_guess` is one more. The phase
        formulation passes them to its seed solve.
    seed : int
        Seed of the random starts (those beyond the deterministic ones).
    workers : int, optional
        Processes for the starts (default: one per start, at most the machine's cores). The
        result does not depend on it.
    sqp_first : bool
        True (default): each start is solved by the multi-start's local solve (SLSQP with row
        and dense-grid exchange) and ``solver`` certifies the best (its rounds run only if no
        start converges). False (``starts=1`` only): ``solver``'s own rounds from the start.
    fallback : bool
        True (default): if no start converges, the least-squares guess is one more start, and
        the solver's rounds run from it if it fails too. False: the solve ends there, failed
        (a sweep's refinement tries a neighbour's solution as its only start).

    Returns
    -------
    Solution (check ``success``; a failed solve is returned, not raised).
    """
    problem, robot = _check_arguments(**locals())  # before any work; defaults filled in
    if isinstance(initial, Solution):
        return _from_neighbour(problem, robot, initial, locals())
    if problem.cost != "torque":  # an energy cost: from the torque optimum (.continuation)
        return _energy_cost(problem, robot, locals())
    if derivatives == "fd":  # finite differences are for comparison: one start, the rounds
        starts, sqp_first = 1, False
    start = time.perf_counter()
    form = formulation_for(robot, problem)
    workers = workers or os.cpu_count() or 1
    early = _EarlyCertificate(form, solver, derivatives, maxiter) if solver in CERTIFIERS else None
    x, records, best, seed_info = _start(
        form, problem, robot, initial, starts, seed, maxiter, workers, sqp_first, fallback, early
    )
    guess_time = time.perf_counter() - start
    run = Rounds(form, solver, derivatives, maxiter, progress)
    if best is None and records and not fallback:
        run.message = f"none of the {len(records)} starts converged (no fallback asked)"
    else:
        x = _optimize(run, x, best, records, seed_info, max_rounds, sqp_first, early)
    wall = time.perf_counter() - start
    return make_solution(
        form, x, robot, solver, derivatives, run, wall, guess_time, records, seed_info, early
    )


def _energy_cost(problem, robot, args: dict) -> Solution:
    """:func:`~.continuation.continue_cost` from the torque optimum that :func:`solve` finds
    with the same arguments ``args``."""
    keys = ("solver", "derivatives", "initial", "max_rounds", "maxiter", "progress", "starts",
            "seed", "workers", "sqp_first", "fallback")  # fmt: skip
    same = {k: args[k] for k in keys}
    return continue_cost(
        problem, robot, lambda p: solve(p, robot, **same), args["solver"], args["derivatives"],
        args["maxiter"], args["max_rounds"], args["progress"],
    )  # fmt: skip


def _from_neighbour(problem, robot, neighbour: Solution, args: dict) -> Solution:
    """A warm re-solve (:func:`~.warm.warm_solve`); if it fails, the cold solve, saying so."""
    warm = warm_solve(
        problem, robot, neighbour, args["derivatives"], args["maxiter"], args["max_rounds"],
        args["progress"],
    )  # fmt: skip
    if warm.success:
        return warm
    cold = solve(
        problem, robot, args["solver"], args["derivatives"], None, args["max_rounds"],
        args["maxiter"], args["progress"], args["starts"], args["seed"], args["workers"],
        args["sqp_first"], args["fallback"],
    )  # fmt: skip
    why = f"the warm re-solve failed ({warm.message}); solved cold: {cold.message}"
    return dataclasses.replace(cold, message=why, wall_time=cold.wall_time + warm.wall_time)


def _optimize(
    run: Rounds,
    x,
    best,
    records,
    seed_info: dict,
    max_rounds: int,
    sqp_first: bool = True,
    early: _EarlyCertificate | None = None,
) -> np.ndarray:
    """From the start to the reported x: the multi-start's best (certified by trust-constr),
    the phase formulation's SLSQP rounds (then certified), or the rounds from one start."""
    form, solver, problem = run.form, run.solver, run.form.problem
    if "seed_message" in seed_info:
        run.message = (
            f"its seed, the time-polynomial solve of the same step ("
            f"{'periodic, ' if problem.periodic else ''}|tau_v| <= {problem.limits.tau_v:g} N m "
            f"at the samples), failed: {seed_info['seed_message']}"
        )
    elif best is not None:  # the multi-start's best: SLSQP converged, feasible on the dense grid
        _found_by_multistart(run, best, _start_count(records))
        if solver in CERTIFIERS:
            done = None if early is None else early.result(best)
            if done is not None:  # certified while the other starts ran
                x = done
                run.adopt(early.run)
                run.certified_early = True
                form.set_grid(early.grid)
                for entry in early.run.history if run.progress is not None else ():
                    run.progress(entry)
            else:
                found, grid = x, form.grid
                x = run.certify(x, max_rounds)
                x = _no_worse(run, x, found, grid)
    elif solver in CERTIFIERS and seed_info and sqp_first:  # phase: find, then certify
        finder = Rounds(form, "SLSQP", run.derivatives, run.maxiter, run.progress)
        x = finder.rounds(x, max_rounds)
        run.adopt(finder)
        if finder.converged and dense_check(form, x, FEASIBILITY_TOL).worst <= FEASIBILITY_TOL:
            found, grid = x, form.grid
            x = _no_worse(run, run.certify(x, max_rounds), found, grid)
    else:  # one start through the rounds
        x = run.rounds(x, max_rounds)
    return x


def _no_worse(run: Rounds, x: np.ndarray, found: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """x, unless the certificate (and the rounds after it) ended short of a feasible optimum:
    then ``found``, the feasible SLSQP optimum it started from (on its ``grid``), is what is
    reported, as not certified (never a worse point than the best feasible one found)."""
    form = run.form
    if run.converged and dense_check(form, x, FEASIBILITY_TOL).worst <= FEASIBILITY_TOL:
        return x
    form.set_grid(grid)
    run.converged, run.status = False, NOT_CERTIFIED
    run.message = (
        f"the certificate did not end at a feasible optimum ({run.message}); reported instead, "
        f"not certified: the best feasible point found, SLSQP's optimum J = {form.cost(found):.6g}"
    )
    return found


def _found_by_multistart(run: Rounds, best: dict, count: int) -> None:
    """The run's state after the multi-start found ``best`` (of ``count`` starts)."""
    run.iterations, run.converged, run.status = best["iterations"], True, 0
    run.message = (
        f"multi-start: start {best['start']} of {count}"
        + (", solved again on the grid it grew" if best.get("retry") else "")
        + ", SLSQP converged and feasible on the dense grid"
    )


class _EarlyCertificate:
    """trust-constr's certificate of the first feasible start, run while the other starts are
    still solving on the workers (:func:`~rabbit_pin.solver.starts.multistart`'s ``early``). The
    solve adopts it if that start turns out the best; it is the same computation
    :meth:`~rabbit_pin.solver.rounds.Rounds.certify` would make afterwards (same x, grid and
    message), so the result does not depend on whether it ran. Only the certificate's own
    attempts run here; if they fail, the solve certifies (and falls back) as usual."""

    def __init__(self, form: Formulation, solver: str, derivatives: str, maxiter: int) -> None:
        self.form, self.solver, self.derivatives, self.maxiter = form, solver, derivatives, maxiter
        self.start: int | None = None
        self.run: Rounds | None = None
        self.x: np.ndarray | None = None
        self.grid: np.ndarray | None = None
        self._report: tuple | None = None

    def __call__(self, candidate: dict, count: int) -> None:
        self.form.set_grid(candidate["grid"])
        run = Rounds(self.form, self.solver, self.derivatives, self.maxiter, None)
        _found_by_multistart(run, candidate, count)
        self.x, _ = run.certificate(candidate["z"])
        self.start, self.run, self.grid = candidate["start"], run, self.form.grid
        # the dense-grid report too, while the other starts still run (it is the same
        # computation the solve makes for the x it returns)
        self._report = None if self.x is None else dense_report(self.form, self.x)

    def report(self, x: np.ndarray) -> tuple | None:
        """:func:`~.outcome.dense_report` of x if x is the early certificate's."""
        if self.x is None or not np.array_equal(x, self.x):
            return None
        return self._report

    def result(self, best: dict) -> np.ndarray | None:
        """The certified x if ``best`` is the start certified early (and it converged)."""
        if self.x is None or best.get("retry") or best["start"] != self.start:
            return None
        return self.x


def _start_count(records: list[dict]) -> int:
    """The multi-start's starts (a start solved again counts once)."""
    return sum(not r.get("retry", False) for r in records)
