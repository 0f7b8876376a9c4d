"""One point of a sweep, solved on a worker process."""

from __future__ import annotations

import time
from functools import lru_cache

import numpy as np

from .grid import AXES

#: Columns of the atlas that describe the run, not the result: excluded when two runs of the
#: same sweep are compared.
RUN_COLUMNS = ("wall_time",)
METRIC_COLUMNS = (
    "max_abs_u_all",
    "max_abs_dq",
    "max_friction",
    "min_fz",
    "max_abs_tau_v",
    "min_clearance",
    "min_clearance_slack",
    "min_body_clearance",
    "joint_range_slack",
    "boundary_error",
    "cost_trapezoid",
    "work_positive",
    "work_absolute",
    "work_net",
    "distance",
    "cot_mechanical",
    "electrical_energy",
    "cot_electrical",
    "periodicity_residual",
    "impact_friction",
    "liftoff_speed",
    "max_violation",
)
#: max |u| per joint (stance knee, stance hip, swing hip, swing knee), from metrics["max_abs_u"].
U_COLUMNS = (
    "max_abs_u_stance_knee",
    "max_abs_u_stance_hip",
    "max_abs_u_swing_hip",
    "max_abs_u_swing_knee",
)


class _Timeout(Exception):
    pass


@lru_cache(maxsize=4)
def _robot(name: str):
    from ..model import load_biped

    return load_biped(name)


#: How the refinement pass (:mod:`rabbit_pin.sweep.refine`) solves from a neighbour: its
#: solution as the only start of the local solve (fallback off), or the solver's own rounds
#: from it (trust-constr's interior point, which converges on level ground where SLSQP's local
#: solve fails at every start: RABBIT's level step at T = 0.4 s, 1205.4 in 2.5 s).
REFINE_MODES = ("start", "rounds")


def solve_point(
    point: dict, settings: dict, initial: list | None = None, refine: str | None = None
) -> dict:
    """Solve one grid point; never raises (a failure is a row). Runs on the workers.

    ``initial``: a neighbour's solution.json (a path: a warm re-solve from that Solution, the
    cold solve if it fails) or its coefficients (one more start beside the default ones); with
    ``refine`` (one of :data:`REFINE_MODES`) the refinement's single start."""
    if refine is not None and (refine not in REFINE_MODES or initial is None):
        raise ValueError(f"refine={refine!r} needs an initial; expected one of {REFINE_MODES}")
    only = refine is not None
    from ..solver import solve

    start = time.perf_counter()
    row = {a: point[a] for a in AXES}

    def run(init):
        def watchdog(_entry):
            if time.perf_counter() - start > settings["timeout"]:
                raise _Timeout

        robot = _robot(settings["robot"])
        problem = point_problem(point, settings, robot)
        return solve(
            problem,
            robot,
            solver=settings["solver"],
            initial=_initial(init),
            maxiter=settings["maxiter"],
            progress=watchdog,
            # the sweep's processes are the parallelism: no pool of starts inside a worker
            # (its processes would not die with the driver, and would oversubscribe the cores)
            workers=1,
            starts=1 if only else None,
            fallback=not only,
            sqp_first=refine != "rounds",
        )

    try:
        sol, used = None, "default"
        if initial is not None:
            sol, used = run(initial), "warm"
        if not only and (sol is None or not sol.success):
            cold = run(None)
            if sol is None or cold.success or cold.cost < sol.cost:
                sol, used = cold, ("default" if sol is None else "default (warm start failed)")
        row.update(
            success=bool(sol.success),
            status=int(sol.status),
            message=sol.message,
            cost=float(sol.cost),
            iterations=int(sol.iterations),
            start=used,
        )
        # the electrical ones are NaN for a robot without motor data
        row.update({k: float(sol.metrics.get(k, np.nan)) for k in METRIC_COLUMNS})
        row.update(zip(U_COLUMNS, map(float, sol.metrics["max_abs_u"]), strict=True))
        row["coefficients"] = np.asarray(sol.coefficients).tolist()
        # saved by the driver under DIR/points/<key>/, with the robot's fingerprint
        row["solution"] = sol.for_robot(_robot(settings["robot"])).to_dict()
    except _Timeout:
        row.update(_failed(f"timed out after {settings['timeout']:g} s"))
    except Exception as exc:  # a failed point is a row, the sweep goes on
        row.update(_failed(f"{type(exc).__name__}: {exc}"))
    row["wall_time"] = time.perf_counter() - start
    return row


def _initial(init):
    """A start from ``init``: None, the Solution at a path (None if it cannot be read), or
    coefficients."""
    if init is None:
        return None
    if isinstance(init, str):
        from ..errors import RabbitPinError
        from ..solution import Solution

        try:
            return Solution.load(init)
        except RabbitPinError:
            return None
    return np.asarray(init)


def point_problem(point: dict, settings: dict, robot):
    """The problem of a grid point (:func:`~rabbit_pin.postures.stair_problem` of its stairs,
    duration and friction, with the sweep's samples and dense grid)."""
    from ..postures import stair_problem
    from ..problem import limits_for

    return stair_problem(
        robot,
        rise=point["rise"],
        tread=point["tread"],
        duration=point["duration"],
        limits=limits_for(robot, mu=point["mu"]),
        samples=settings["samples"],
        dense_factor=settings["dense_factor"],
        periodic=settings.get("periodic", False),
        free_posture=settings.get("free_posture", False),
        degree=settings.get("degree", 4),
    )


def _failed(reason: str) -> dict:
    return {
        "success": False,
        "status": -1,
        "message": reason,
        "cost": float("nan"),
        "iterations": 0,
        "start": "",
        **{k: float("nan") for k in (*METRIC_COLUMNS, *U_COLUMNS)},
        "coefficients": None,
    }
