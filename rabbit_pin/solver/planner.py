"""Re-planning over a family of problems: :class:`Planner` holds the last optimum and solves the
next problem of the family warm from it (:mod:`.warm`)."""

from __future__ import annotations

from ..errors import InvalidArgumentError
from ..model import Biped
from ..postures import stair_problem
from ..solution import Solution
from .driver import solve

#: What :meth:`Planner.solve` may change from one problem to the next.
CHANGES = ("rise", "tread", "duration")


class Planner:
    """Solve a family of steps, each warm from the last optimum.

    Parameters
    ----------
    robot : Biped
    **problem : the :func:`~rabbit_pin.postures.stair_problem` arguments of the family (rise,
        tread, duration, postures, limits, formulation ...); the first :meth:`solve` starts
        from them.
    solve_options : dict, optional
        Passed to :func:`~rabbit_pin.solver.solve` (solver, starts, workers, ...).

    Examples
    --------
    >>> planner = rp.Planner(robot, rise=0.2, tread=0.4)   # doctest: +SKIP
    >>> first = planner.solve()                           # cold: the multi-start
    >>> next_ = planner.solve(rise=0.21)                  # warm from the 20 cm optimum
    """

    def __init__(self, robot: Biped, solve_options: dict | None = None, **problem) -> None:
        if not isinstance(robot, Biped):
            raise TypeError(f"robot={robot!r}; expected a rabbit_pin.Biped (rp.load_rabbit())")
        self.robot, self.problem_args = robot, dict(problem)
        self.options = dict(solve_options or {})
        stair_problem(robot, **self.problem_args)  # a bad family fails here, before any solve
        self.last: Solution | None = None

    def solve(self, **changes) -> Solution:
        """The problem with ``changes`` (some of :data:`CHANGES`), warm from the last optimum
        (a cold solve the first time, or while no optimum was reached). The changes stay for
        the next call."""
        unknown = sorted(set(changes) - set(CHANGES))
        if unknown:
            raise InvalidArgumentError(f"Planner.solve: {unknown}; expected some of {CHANGES}")
        self.problem_args.update(changes)
        problem = stair_problem(self.robot, **self.problem_args)
        start = self.last if self.last is not None and self.last.success else None
        sol = solve(problem, self.robot, initial=start, **self.options)
        if sol.success:
            self.last = sol
        return sol
