"""The outcome of a solve: the motion on the dense grid, its metrics and verdict, and the
:class:`~rabbit_pin.Solution` that records them with what the solver did."""

from __future__ import annotations

import numpy as np

from ..formulations import Formulation
from ..model.identity import robot_record
from ..solution import FEASIBILITY_TOL, Solution, metrics, verdict
from .adapters import hessian_name
from .sqp import kkt_check


def dense_report(form: Formulation, x: np.ndarray) -> tuple:
    """The motion at x on the dense grid, its inverse dynamics and its metrics (those of the
    problem as solved: with free ends, at their values at x)."""
    p, robot = form.solved_problem(x), form.robot
    s = form.motion(x, form.dense_grid)
    idd = robot.inverse_dynamics(s.q, s.dq, s.ddq, p.stance)
    met = metrics(robot, p, s.t, s.q, s.dq, s.ddq, form.extra_metrics(x), idd)
    met["cost_quadrature"] = form.cost(x)
    return s, idd, met


def make_solution(
    form, x, robot, solver, derivatives, run, wall, guess_time, records, seed_info, early=None
) -> Solution:
    p = form.solved_problem(x)
    report = None if early is None else early.report(x)  # computed while the starts ran
    s, idd, met = dense_report(form, x) if report is None else report
    feasible = met["max_violation"] <= FEASIBILITY_TOL
    kkt = kkt_check(form, x) if np.all(np.isfinite(x)) else None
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
            "certified_early": run.certified_early,
            "rounds": run.records,
            "kkt": kkt,
            "grid": [float(v) for v in form.grid],
            "grid_end": float(form.end),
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
        robot_model=robot_record(robot),
        history=run.history,
        basis=form.basis_description,
    )
