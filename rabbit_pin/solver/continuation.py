"""Energy costs (``ClimbProblem.cost`` "work", "electrical", "cot") by continuation.

Their integrands have kinks (:mod:`rabbit_pin.energy`), so they are not solved cold. The solve
of an energy cost is: the torque optimum of the same problem first (the paper's J, by the
driver's usual strategy: multi-start, certificate), then the energy cost re-solved from it by
SLSQP's rounds with dense-grid exchange (:class:`~.rounds.Rounds`) at each smoothing of
:data:`~rabbit_pin.energy.CONTINUATION` in turn, largest first, each from the last stage's
end (the last one feasible on the dense grid) and on its grid, the last at the problem's own
``cost_smoothing`` and certified by the solver (the trust-region SQP by default; SLSQP took
40-80 iterations per stage of the default climb where the trust-region SQP's own rounds took
350-1600, and on the exact step they diverged). The verdict is the last stage's; every stage
is recorded in ``solver["continuation"]``. The optimum is a local one, reached from the torque
optimum.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from ..energy import CONTINUATION, COST_SMOOTHING, require_motors, units
from ..formulations import formulation_for
from ..model import Biped
from ..problem import ClimbProblem
from ..solution import FEASIBILITY_TOL, Solution
from .adapters import CERTIFIERS
from .dense import dense_check
from .outcome import make_solution
from .rounds import Rounds
from .warm import neighbour_grid

STAGE_SOLVER = "SLSQP"
#: A stage's rows are enforced on a grid this many times finer than the problem's samples (and
#: at the points the last optimum's grid gained): an energy optimum rides its limits (torque,
#: speed, clearance) over whole stretches, and between the samples of the problem's own grid
#: the exact step's electrical optimum went through the stairs round after round (its stage
#: failed); on a 4x grid it converged.
STAGE_GRID = 4
#: A stage record's key -> the metric that is that cost's exact value on the dense grid.
EXACT_METRIC = {
    "J": "cost_trapezoid",
    "work": "work_absolute",
    "cot": "cot_mechanical",
    "electrical": "electrical_energy",
}


def continue_cost(
    problem: ClimbProblem,
    robot: Biped,
    solve_torque: Callable[[ClimbProblem], Solution],
    solver: str,
    derivatives: str,
    maxiter: int,
    max_rounds: int,
    progress,
) -> Solution:
    """The :class:`~rabbit_pin.Solution` of an energy-cost ``problem`` (the module
    docstring); ``solve_torque(p)`` solves the torque problem ``p`` (the driver's solve).

    Raises
    ------
    RobotSpecError
        The electrical cost for a robot without motor data, before any solve.
    """
    require_motors(robot, problem.cost)
    start = time.perf_counter()
    power, _ = units(robot, problem.stance)
    torque = solve_torque(problem.with_(cost="torque", cost_smoothing=COST_SMOOTHING))
    sol = start_from = torque
    stages = [_record(torque, None, power)]
    for k, factor in enumerate(CONTINUATION):
        stage = problem.with_(cost_smoothing=min(1.0, factor * problem.cost_smoothing))
        last = k == len(CONTINUATION) - 1
        sol = _stage(stage, robot, start_from, solver, derivatives, maxiter, max_rounds,
                     progress, last)  # fmt: skip
        stages.append(_record(sol, stage, power))
        if sol.metrics["max_violation"] <= FEASIBILITY_TOL:  # an infeasible end is no start
            start_from = sol
    feasible = "" if torque.success else ", itself not a feasible optimum"
    message = (
        f"cost {problem.cost!r} by continuation from the torque optimum (J = {torque.cost:.6g}"
        f"{feasible}) over {len(CONTINUATION)} smoothings: {sol.message}"
    )
    return dataclasses.replace(
        sol,
        message=message,
        iterations=sum(s["iterations"] for s in stages),
        wall_time=time.perf_counter() - start,
        solver={**sol.solver, "continuation": stages},
    )


def _stage(problem, robot, previous, solver, derivatives, maxiter, max_rounds, progress, last):
    """``problem`` re-solved from ``previous`` (its optimum and grid) by SLSQP's rounds; the
    ``last`` stage's optimum, or any feasible point SLSQP did not converge at, then certified
    by ``solver`` if it is a certifier (its attempts only: if they fail, SLSQP's point and
    verdict are kept and the message says so)."""
    start = time.perf_counter()
    form = formulation_for(robot, problem)
    x = form.warm_start(previous)
    fine = np.linspace(0.0, form.end, (problem.samples - 1) * STAGE_GRID + 1)
    form.set_grid(np.concatenate((fine, neighbour_grid(form, previous))))
    run = Rounds(form, STAGE_SOLVER, derivatives, maxiter, progress)
    x = run.rounds(x, max_rounds)
    feasible = dense_check(form, x, FEASIBILITY_TOL).worst <= FEASIBILITY_TOL
    method = "SLSQP"
    # certified: the last stage's optimum, and a feasible point where SLSQP stopped short (its
    # line search failed: the default climb's first stage with regeneration, on 64 nodes)
    if feasible and (last or not run.converged) and solver in CERTIFIERS:
        grid, cert = form.grid, Rounds(form, solver, derivatives, maxiter, progress)
        cert.adopt(run)
        certified, tried = cert.certificate(x)
        if certified is not None:
            x, run, method = certified, cert, solver
        else:
            form.set_grid(grid)
            what = "not certified" if run.converged else "and no certificate"
            run.message += f" (SLSQP's rounds; {what}: {'; '.join(tried)})"
    wall = time.perf_counter() - start
    return make_solution(form, x, robot, method, derivatives, run, wall, 0.0, [], {}, None)


def _record(sol: Solution, problem: ClimbProblem | None, power: float) -> dict:
    """One stage of the continuation: its cost, smoothing (fraction; and in W), the optimizer's
    value (smoothed, by quadrature), the exact values on the dense grid of every cost (J, |W|,
    the mechanical COT, E with a motor model), its verdict and iterations."""
    out = {"cost": "torque" if problem is None else problem.cost, "value": sol.cost}
    if problem is not None:
        out.update(smoothing=problem.cost_smoothing, smoothing_power=problem.cost_smoothing * power)
    out.update({key: float(sol.metrics[m]) for key, m in EXACT_METRIC.items() if m in sol.metrics})
    out.update(success=sol.success, iterations=sol.iterations, time=sol.wall_time)
    out["message"] = sol.message
    return out
