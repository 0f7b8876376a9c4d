"""Warm re-solves: a problem solved from a neighbouring problem's :class:`~rabbit_pin.Solution`
(other stairs, duration or limits; the same formulation and degree).

What the neighbour knows and the re-solve reuses: its optimum (the start), its grid (the
dense-grid points that joined its optimizer's samples, scaled to the new duration), and so the
rows near their limits there (which the rounds carry). It is solved by the trust-region SQP's
rounds (:mod:`.sqp`: a few QPs, each warm-started by DAQP from the last active set), with the
dense-grid exchange; no multi-start. :func:`~.driver.solve` falls back to the cold solve when
the warm one fails.
"""

from __future__ import annotations

import time

import numpy as np

from ..formulations import formulation_for
from .outcome import make_solution
from .rounds import Rounds

#: A warm re-solve's iteration limit per round and its rounds: from a neighbour's optimum it
#: converges in 8-20 iterations or not at all (then the cold solve decides, see solve()).
WARM_MAXITER, WARM_ROUNDS = 80, 4


def neighbour_grid(form, neighbour) -> np.ndarray:
    """The neighbour's optimizer grid in this formulation's units: times scaled to this T
    (time grids), phases as they are."""
    grid = np.asarray((neighbour.solver or {}).get("grid", []), dtype=float)
    end = float((neighbour.solver or {}).get("grid_end", form.end))
    if not len(grid) or not np.all(np.isfinite(grid)) or end <= 0.0:
        return np.zeros(0)
    return np.clip(grid * (form.end / end), 0.0, form.end)


def warm_solve(problem, robot, neighbour, derivatives, maxiter, max_rounds, progress):
    """The :class:`~rabbit_pin.Solution` of ``problem`` re-solved from ``neighbour``'s."""
    start = time.perf_counter()
    form = formulation_for(robot, problem)
    x = form.warm_start(neighbour)
    form.set_grid(np.concatenate((form.grid, neighbour_grid(form, neighbour))))
    run = Rounds(form, "sqp", derivatives, min(maxiter, WARM_MAXITER), progress)
    x = run.rounds(x, min(max_rounds, WARM_ROUNDS))
    run.message = (
        f"warm re-solve from a neighbour's optimum (J = {neighbour.cost:.6g}) by the "
        f"trust-region SQP: {run.message}"
    )
    wall = time.perf_counter() - start
    return make_solution(form, x, robot, "sqp", derivatives, run, wall, 0.0, [], {}, None)
