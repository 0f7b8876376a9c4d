"""Gait atlas: one solve per point of a parameter grid, on local processes or a Dask cluster.

The grid is the product of the axes ``rise``, ``tread``, ``duration`` and ``mu`` (each a
``start:stop:count`` range or one value). Every point is the problem
:func:`~rabbit_pin.postures.stair_problem` builds for its stairs (boundary configurations
computed, also for the paper's 20 x 40 cm), solved by :func:`~rabbit_pin.solver.solve`.

Execution goes through one interface, a :class:`concurrent.futures.Executor`: a
``ProcessPoolExecutor`` locally, or a Dask ``Client(address).get_executor()`` with
``--scheduler``. The schedule does not depend on the executor:

* **Warm starts.** Points that share stairs and mu form a chain along the duration axis,
  solved in order of T; a point starts from the Bernstein coefficients of its predecessor's
  solution when that one succeeded (the boundary configurations are the same, and Bernstein
  coefficients do not depend on T), and falls back to the default initial guess when the warm
  start fails. A point's inputs are therefore fixed by the grid alone, and so is its row,
  whichever executor or worker ran it. Chains run in parallel.
* **Resumable.** Each finished point is appended to ``DIR/rows.jsonl`` (flushed and synced) as
  it completes; a rerun of the same command skips the recorded points and continues the chains
  from the recorded coefficients. A half-written last line (a killed driver) is ignored.
* **Refinement.** Once every point is solved, each is re-solved from its cheaper neighbours
  one grid step away in rise or duration (:mod:`rabbit_pin.sweep.refine`); improvements go to
  ``DIR/refined.jsonl``, applied over ``rows.jsonl`` (:func:`sweep_rows`).
* **Failures are rows.** A point that raises, or exceeds its wall-time limit, is recorded as
  failed with the reason, and the sweep goes on.

* **One sweep per directory.** ``DIR/.lock`` (``fcntl.flock``) refuses a second sweep into a
  directory while one runs, and a directory that holds a sweep of another grid or other
  settings (``DIR/sweep.json``) is refused too: rerun that sweep to resume it.
* **Bounded.** A grid has at most :data:`MAX_POINTS` points, refused before it is built.
* **Workers die with the driver.** Local worker processes get PR_SET_PDEATHSIG (Linux) and a
  watchdog thread polling their parent: a killed driver leaves no solver running.

At the end ``DIR/atlas.csv`` holds one row per point in grid order (parameters, success,
status, message, cost, every scalar metric, iterations, wall time, the start used) and
``DIR/atlas.png`` the feasibility/cost map over two chosen axes. Each solved point's solution is
saved as ``DIR/points/<key>/solution.json`` (:func:`point_dir`), for ``rabbit-pin report DIR``.
"""

from ..processes import die_with_parent
from .atlas import plot_atlas, read_table, table_columns, text_progress, write_table
from .driver import (
    check_grid,
    check_points,
    executor_for,
    locked,
    read_rows,
    run_sweep,
    sweep_rows,
)
from .grid import (
    AXES,
    DEFAULTS,
    MAX_POINTS,
    SweepSpec,
    parse_axes,
    parse_range,
    point_dir,
    point_key,
)
from .point import METRIC_COLUMNS, RUN_COLUMNS, U_COLUMNS, solve_point

__all__ = [
    "AXES",
    "DEFAULTS",
    "MAX_POINTS",
    "METRIC_COLUMNS",
    "RUN_COLUMNS",
    "U_COLUMNS",
    "SweepSpec",
    "check_grid",
    "check_points",
    "die_with_parent",
    "executor_for",
    "locked",
    "parse_axes",
    "parse_range",
    "plot_atlas",
    "point_dir",
    "point_key",
    "read_rows",
    "sweep_rows",
    "read_table",
    "run_sweep",
    "solve_point",
    "table_columns",
    "text_progress",
    "write_table",
]
