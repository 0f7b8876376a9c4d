"""The sweep's refinement pass: each point re-solved from its cheaper grid neighbours.

The duration chains warm-start each point from its shorter-duration neighbour only, and the
shortest durations start cold, so a point can sit in a worse local optimum than a neighbour's
solution leads to (measured on RABBIT's atlas: 12.5 cm, 0.4 s at J = 542.5 from its own starts,
469.4 warm-started from the 10 or 15 cm point of the same duration). After every point is
solved, each one is re-solved from every neighbour one grid step away in rise or duration (same
tread and mu) whose feasible optimum is cheaper by :data:`REFINE_RATIO` or more (or from every
feasible neighbour if the point has none), with that neighbour's coefficients as its single
start (a point with no feasible optimum: the solver's rounds from it); the cheapest feasible
result replaces the point's row if it is cheaper.

The jobs depend only on the rows of the first pass, and the results are merged in grid order
once all have finished (ties by neighbour order), so the outcome does not depend on the number
of workers; the merged rows are written to ``refined.jsonl`` in one atomic write and applied
over ``rows.jsonl`` (:func:`rabbit_pin.sweep.driver.sweep_rows`). A sweep stopped during the
pass runs it again when resumed.
"""

from __future__ import annotations

from concurrent.futures import Executor

from .grid import AXES, SweepSpec, neighbour_start, point_key

#: A neighbour's optimum is tried as a start when it is cheaper than the point's by this factor.
REFINE_RATIO = 1.1
#: The axes along which neighbours are taken.
REFINE_AXES = ("rise", "duration")


def neighbours(spec: SweepSpec, point: dict) -> list[dict]:
    """The grid points one step away from ``point`` along :data:`REFINE_AXES`."""
    out = []
    for axis in REFINE_AXES:
        values = spec.values(axis)
        i = min(range(len(values)), key=lambda k: abs(values[k] - point[axis]))
        for j in (i - 1, i + 1):
            if 0 <= j < len(values):
                out.append({**point, axis: values[j]})
    return out


def jobs(spec: SweepSpec, done: dict) -> list[tuple[dict, dict]]:
    """(point, neighbour row) pairs to re-solve, in grid order, see the module docstring."""
    out = []
    for p in spec.points():
        row = done[point_key(p)]
        for n in neighbours(spec, p):
            nb = done.get(point_key(n))
            if nb is None or not nb["success"] or nb.get("coefficients") is None:
                continue
            if not row["success"] or nb["cost"] * REFINE_RATIO < row["cost"]:
                out.append(({a: p[a] for a in AXES}, nb))
    return out


def refine(
    spec: SweepSpec, done: dict, executor: Executor, settings: dict, solve, out=None
) -> list[dict]:
    """Run :func:`jobs` on ``executor`` (``solve`` is :func:`~rabbit_pin.sweep.point.
    solve_point`; ``out``, the sweep's folder, where the neighbours' solutions are, for warm
    re-solves from them); returns the improved rows, in grid order."""
    todo = jobs(spec, done)
    # a feasible point tries the neighbour's solution as its local solve's only start; one with
    # no feasible optimum, the solver's rounds from it (see rabbit_pin.sweep.point.REFINE_MODES)
    futures = [
        executor.submit(
            solve,
            p,
            settings,
            nb["coefficients"] if out is None else neighbour_start(out, nb),
            "start" if done[point_key(p)]["success"] else "rounds",
        )
        for p, nb in todo
    ]
    best: dict[tuple, dict] = {}
    for (p, nb), fut in zip(todo, futures, strict=True):
        new = fut.result()
        key = point_key(p)
        old = best.get(key, done[key])
        if new["success"] and (not old["success"] or new["cost"] < old["cost"] - 1e-9):
            where = ", ".join(f"{a} {nb[a]:g}" for a in REFINE_AXES)
            best[key] = {**new, "start": f"refined: warm from {where}"}
    return [best[point_key(p)] for p in spec.points() if point_key(p) in best]
