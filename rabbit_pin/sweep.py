"""Gait atlas: one solve per point of a parameter grid, on local processes or a Dask cluster.

The grid is the product of the axes ``rise``, ``tread``, ``duration`` and ``mu`` (each a
``start:stop:count`` range or one value). Every point is the problem
:func:`~rabbit_pin.problem.stair_problem` builds for its stairs (boundary configurations
computed, also for the paper's 20 x 40 cm), solved by :func:`~rabbit_pin.solve.solve`.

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
* **Failures are rows.** A point that raises, or exceeds its wall-time limit, is recorded as
  failed with the reason, and the sweep goes on.

At the end ``DIR/atlas.csv`` holds one row per point in grid order (parameters, success,
status, message, cost, every scalar metric, iterations, wall time, the start used) and
``DIR/atlas.png`` the feasibility/cost map over two chosen axes. Each solved point's solution is
saved as ``DIR/points/<key>/solution.json`` (:func:`point_dir`), for ``rabbit-pin report DIR``.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from .errors import InvalidArgumentError, SweepError

AXES = ("rise", "tread", "duration", "mu")
DEFAULTS = {"rise": 0.2, "tread": 0.4, "duration": 0.5, "mu": 0.69}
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
    "joint_range_slack",
    "boundary_error",
    "cost_trapezoid",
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


def parse_range(text: str, name: str) -> list[float]:
    """``"a:b:n"`` -> n values from a to b (inclusive); ``"a"`` -> [a]."""
    parts = str(text).split(":")
    try:
        if len(parts) == 1:
            values = [float(parts[0])]
        elif len(parts) == 3:
            count = int(parts[2])
            if count < 1:
                raise ValueError
            values = np.linspace(float(parts[0]), float(parts[1]), count).tolist()
        else:
            raise ValueError
    except ValueError:
        raise InvalidArgumentError(
            f"--{name} {text!r}: expected a value or start:stop:count (count >= 1)"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise InvalidArgumentError(f"--{name} {text!r}: values must be finite")
    return [round(v, 12) for v in values]


@dataclass(frozen=True)
class SweepSpec:
    """The grid and the solve settings shared by every point."""

    axes: dict = field(default_factory=lambda: {k: [v] for k, v in DEFAULTS.items()})
    robot: str = "rabbit"
    solver: str = "trust-constr"
    samples: int = 41
    dense_factor: int = 10
    maxiter: int = 3000
    timeout: float = 300.0  # wall-time limit per point [s]

    def __post_init__(self) -> None:
        for k in self.axes:
            if k not in AXES:
                raise InvalidArgumentError(f"unknown sweep axis {k!r}; expected one of {AXES}")
        if not self.timeout > 0:
            raise InvalidArgumentError(f"timeout={self.timeout}; expected > 0 seconds")

    def values(self, axis: str) -> list[float]:
        return list(self.axes.get(axis, [DEFAULTS[axis]]))

    def points(self) -> list[dict]:
        """Every grid point, in grid order (rise, tread, duration, mu; last fastest)."""
        grids = np.meshgrid(*(self.values(a) for a in AXES), indexing="ij")
        return [
            {a: float(g.flat[i]) for a, g in zip(AXES, grids, strict=True)}
            for i in range(grids[0].size)
        ]

    def chains(self) -> list[list[dict]]:
        """Points sharing stairs and mu, in increasing duration (the warm-start order)."""
        out: dict[tuple, list[dict]] = {}
        for p in self.points():
            out.setdefault((p["rise"], p["tread"], p["mu"]), []).append(p)
        return [sorted(c, key=lambda p: p["duration"]) for c in out.values()]

    def settings(self) -> dict:
        return {
            "robot": self.robot,
            "solver": self.solver,
            "samples": self.samples,
            "dense_factor": self.dense_factor,
            "maxiter": self.maxiter,
            "timeout": self.timeout,
        }


def point_key(p: dict) -> tuple:
    return tuple(round(float(p[a]), 9) for a in AXES)


def point_dir(p: dict) -> str:
    """Folder of a point's ``solution.json`` inside the sweep's directory: ``points/<key>``."""
    return "points/" + "_".join(f"{a}{v!r}" for a, v in zip(AXES, point_key(p), strict=True))


def _save_point(out: Path, row: dict, solution: dict) -> None:
    """Write a point's solution.json atomically (temp name, then os.replace); a failure to
    write it is a warning, not the end of the sweep (the row is recorded all the same)."""
    folder = out / point_dir(row)
    tmp = folder / f".solution.json.{os.getpid()}.tmp"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(solution))
        os.replace(tmp, folder / "solution.json")
    except OSError as exc:
        print(
            f"rabbit-pin sweep: warning: cannot save {folder}/solution.json: {exc}", file=sys.stderr
        )
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)


# ------------------------------------------------------------------------------ one point
class _Timeout(Exception):
    pass


@lru_cache(maxsize=4)
def _robot(name: str):
    from .model import load_biped

    return load_biped(name)


def solve_point(point: dict, settings: dict, initial: list | None = None) -> dict:
    """Solve one grid point; never raises (a failure is a row). Runs on the workers."""
    from .problem import limits_for, stair_problem
    from .solve import solve

    start = time.perf_counter()
    row = {a: point[a] for a in AXES}

    def run(init):
        def watchdog(_entry):
            if time.perf_counter() - start > settings["timeout"]:
                raise _Timeout

        robot = _robot(settings["robot"])
        problem = stair_problem(
            robot,
            rise=point["rise"],
            tread=point["tread"],
            duration=point["duration"],
            limits=limits_for(robot, mu=point["mu"]),
            samples=settings["samples"],
            dense_factor=settings["dense_factor"],
        )
        return solve(
            problem,
            robot,
            solver=settings["solver"],
            initial=None if init is None else np.asarray(init),
            maxiter=settings["maxiter"],
            progress=watchdog,
        )

    try:
        sol, used = None, "default"
        if initial is not None:
            sol, used = run(initial), "warm"
        if sol is None or not sol.success:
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
        row.update({k: float(sol.metrics[k]) for k in METRIC_COLUMNS})
        row.update(zip(U_COLUMNS, map(float, sol.metrics["max_abs_u"]), strict=True))
        row["coefficients"] = np.asarray(sol.coefficients).tolist()
        row["solution"] = sol.to_dict()  # saved by the driver under DIR/points/<key>/
    except _Timeout:
        row.update(_failed(f"timed out after {settings['timeout']:g} s"))
    except Exception as exc:  # a failed point is a row, the sweep goes on
        row.update(_failed(f"{type(exc).__name__}: {exc}"))
    row["wall_time"] = time.perf_counter() - start
    return row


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


# ------------------------------------------------------------------------------ driver
def read_rows(path: Path) -> dict[tuple, dict]:
    """Finished rows of ``rows.jsonl``; an unparsable (half-written) line is skipped."""
    rows: dict[tuple, dict] = {}
    if not path.exists():
        return rows
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        rows.setdefault(point_key(row), row)
    return rows


def _drop_partial_line(path: Path) -> None:
    """A driver killed mid-write leaves a last line without its newline: cut it, so the next
    row does not join it."""
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as fh:
            fh.truncate(data.rfind(b"\n") + 1)


def _append(fh, row: dict) -> None:
    fh.write(json.dumps(row) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


def run_sweep(
    spec: SweepSpec,
    output: str | Path,
    executor: Executor | None = None,
    workers: int | None = None,
    progress: Callable[[int, int, int, float], None] | None = None,
) -> list[dict]:
    """Solve every point not yet in ``output/rows.jsonl``; return all rows in grid order.

    Parameters
    ----------
    executor : concurrent.futures.Executor, optional
        Default: a ``ProcessPoolExecutor`` of ``workers`` processes (all cores).
    progress : callable(done, failed, total, eta_seconds), optional
    """
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    (out / "sweep.json").write_text(
        json.dumps({"axes": spec.axes, **spec.settings()}, indent=1) + "\n"
    )
    path = out / "rows.jsonl"
    _drop_partial_line(path)
    done = read_rows(path)
    total = len(spec.points())
    own = executor is None
    if own:
        executor = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1)
    settings = spec.settings()
    chains = [list(c) for c in spec.chains()]
    pending: dict = {}
    started = time.perf_counter()
    n_new = 0

    def next_of(chain: list[dict], prev: dict | None = None):
        """Skip the recorded points of a chain; submit its first unfinished one, warm-started
        from its predecessor ``prev`` (the last finished point of the chain)."""
        while chain and point_key(chain[0]) in done:
            prev = done[point_key(chain.pop(0))]
        if chain:
            init = prev["coefficients"] if prev and prev.get("success") else None
            fut = executor.submit(solve_point, chain[0], settings, init)
            pending[fut] = chain

    def report():
        if progress is not None:
            n = len(done)
            failed = sum(not r["success"] for r in done.values())
            per_point = (time.perf_counter() - started) / n_new if n_new else float("nan")
            progress(n, failed, total, per_point * (total - n))

    try:
        with open(path, "a") as fh:
            for chain in chains:
                next_of(chain)
            report()
            while pending:
                finished, _ = wait(list(pending), return_when=FIRST_COMPLETED)
                for fut in finished:
                    chain = pending.pop(fut)
                    try:
                        row = fut.result()
                    except BrokenProcessPool as exc:
                        raise SweepError(
                            f"a worker process died ({exc}); {len(done)} of {total} points are "
                            f"recorded in {path}: rerun the same command to resume"
                        ) from None
                    solution = row.pop("solution", None)
                    if solution is not None:
                        _save_point(out, row, solution)
                    _append(fh, row)
                    done[point_key(row)] = row
                    n_new += 1
                    chain.pop(0)
                    next_of(chain, row)
                report()
    finally:
        if own:
            executor.shutdown(wait=False, cancel_futures=True)
    rows = [done[point_key(p)] for p in spec.points()]
    write_table(rows, out / "atlas.csv")
    return rows


@contextlib.contextmanager
def executor_for(scheduler: str | None):
    """The executor of a sweep: None (run_sweep's own local processes), or a Dask cluster's
    ``Client(scheduler).get_executor()``, closed on exit."""
    if scheduler is None:
        yield None
        return
    try:
        from distributed import Client
    except ImportError:
        raise SweepError("--scheduler needs Dask: pip install 'rabbit-pin[cluster]'") from None
    try:
        client = Client(scheduler, timeout="5s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise SweepError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
    try:
        yield client.get_executor()
    finally:
        client.close()


def table_columns() -> list[str]:
    return [
        *AXES,
        "success",
        "status",
        "message",
        "cost",
        *METRIC_COLUMNS,
        *U_COLUMNS,
        "iterations",
        "start",
        "wall_time",
    ]


def write_table(rows: Iterable[dict], path: str | Path) -> Path:
    cols = table_columns()
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in cols})
    return Path(path)


def read_table(path: str | Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def plot_atlas(spec: SweepSpec, rows: list[dict], path: str | Path, axes=None) -> Path:
    """Cost over two axes (the least cost over the others); failed points marked x."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    varying = [a for a in AXES if len(spec.values(a)) > 1] or ["rise", "duration"]
    ax_x, ax_y = axes or (varying + [a for a in AXES if a not in varying])[:2]
    xs, ys = spec.values(ax_x), spec.values(ax_y)
    cost = np.full((len(ys), len(xs)), np.nan)
    ok = np.zeros_like(cost, dtype=bool)
    for r in rows:
        i, j = ys.index(r[ax_y]), xs.index(r[ax_x])
        if r["success"] and not (cost[i, j] <= r["cost"]):
            cost[i, j], ok[i, j] = r["cost"], True
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if ok.any():
        im = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(cost), shading="flat")
        fig.colorbar(im, ax=ax, label="cost J = ∫Σu² dt [N²·m²·s]")
    bad = [(xs[j], ys[i]) for i in range(len(ys)) for j in range(len(xs)) if not ok[i, j]]
    if bad:
        bx, by = zip(*bad, strict=True)
        ax.plot(bx, by, "kx", ms=9, label="no feasible optimum")
        ax.legend(loc="upper right")
    units = {
        "rise": "rise h [m]",
        "tread": "tread w [m]",
        "duration": "step duration T [s]",
        "mu": "friction available mu",
    }
    ax.set_xlabel(units[ax_x])
    ax.set_ylabel(units[ax_y])
    ax.set_title(f"{spec.robot}: feasible steps and their cost ({len(rows)} points)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def _edges(v: list[float]) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]) if v[0] == 0 else v[0] * np.array([0.9, 1.1])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate(([2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]))


def text_progress(stream=sys.stderr) -> Callable[[int, int, int, float], None]:
    """A one-line progress bar: done/total, failed, ETA."""

    def show(done: int, failed: int, total: int, eta: float) -> None:
        width = 30
        fill = int(width * done / max(total, 1))
        eta_s = "--" if not math.isfinite(eta) else f"{int(eta // 60)}m{int(eta % 60):02d}s"
        stream.write(
            f"\r[{'#' * fill}{'.' * (width - fill)}] {done}/{total} done, {failed} failed, "
            f"ETA {eta_s} "
        )
        if done == total:
            stream.write("\n")
        stream.flush()

    return show
