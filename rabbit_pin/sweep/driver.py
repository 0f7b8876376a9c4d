"""The driver of a sweep: schedule, resume, lock, record (see :mod:`rabbit_pin.sweep`)."""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import replace
from pathlib import Path

from ..errors import InvalidArgumentError, SweepError
from ..outputs import check_kind, check_output_dir, locked_directory
from ..processes import check_workers, die_with_parent, stop_workers
from ..solution import write_atomically
from .atlas import write_table
from .grid import AXES, SweepSpec, neighbour_start, point_dir, point_key
from .point import point_problem, solve_point
from .refine import refine

#: The refinement pass's rows (:mod:`rabbit_pin.sweep.refine`), applied over rows.jsonl.
REFINED_NAME = "refined.jsonl"


def _save_point(out: Path, row: dict, solution: dict) -> None:
    """Write a point's solution.json atomically (:func:`~rabbit_pin.solution.write_atomically`);
    a failure to write it is a warning, not the end of the sweep (the row is recorded all the
    same)."""
    folder = out / point_dir(row)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        write_atomically(folder / "solution.json", json.dumps(solution))
    except OSError as exc:
        print(
            f"rabbit-pin sweep: warning: cannot save {folder}/solution.json: {exc}", file=sys.stderr
        )


@contextlib.contextmanager
def locked(out: Path):
    """Hold DIR/.lock for the sweep's run (:func:`rabbit_pin.outputs.locked_directory`, the
    lock step runs take too): a second sweep into the same directory is refused instead of
    solving every point twice."""
    with locked_directory(out, "sweep", SweepError):
        yield


def check_grid(spec: SweepSpec, out: Path) -> None:
    """A directory that holds a sweep holds one grid: rows of another grid or other settings
    in it are refused (its atlas.csv and rows would be mixed or replaced)."""
    path = out / "sweep.json"
    if not path.exists():
        return
    try:
        old = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise SweepError(f"{path}: unreadable ({exc}); expected a sweep's settings") from None
    new = json.loads(json.dumps({"axes": spec.axes, **spec.settings()}))
    if not isinstance(old, dict):
        raise SweepError(f"{path}: not a sweep's settings")
    diff = sorted(k for k in set(old) | set(new) if k != "timeout" and old.get(k) != new.get(k))
    if diff:
        detail = "; ".join(f"{k}: {old.get(k)!r} there, {new.get(k)!r} now" for k in diff)
        raise SweepError(
            f"{out} holds a sweep of another grid ({detail}); rerun that sweep to resume it, "
            "or choose another -o"
        )


def read_rows(path: Path, last: bool = False) -> dict[tuple, dict]:
    """Finished rows of ``rows.jsonl`` (the first of a point's, or with ``last`` the last);
    an unparsable (half-written) line is skipped."""
    rows: dict[tuple, dict] = {}
    if not path.exists():
        return rows
    for line in path.read_text(errors="replace").splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if not isinstance(row, dict) or not all(a in row for a in AXES):
            continue  # not a row of a sweep (a damaged line): solved again
        if last:
            rows[point_key(row)] = row
        else:
            rows.setdefault(point_key(row), row)
    return rows


def sweep_rows(directory: Path) -> dict[tuple, dict]:
    """A sweep directory's rows: ``rows.jsonl`` with ``refined.jsonl`` (the refinement pass,
    :mod:`rabbit_pin.sweep.refine`) applied over it."""
    directory = Path(directory)
    rows = read_rows(directory / "rows.jsonl")
    refined = read_rows(directory / REFINED_NAME, last=True)
    return {**rows, **{k: v for k, v in refined.items() if k in rows}}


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

    The directory is locked for the run (:func:`locked`) and holds one grid
    (:func:`check_grid`); local worker processes end with the driver (:func:`die_with_parent`).

    Parameters
    ----------
    executor : concurrent.futures.Executor, optional
        Default: a ``ProcessPoolExecutor`` of ``workers`` processes (all cores).
    progress : callable(done, failed, total, eta_seconds), optional

    Raises
    ------
    TypeError
        An argument of the wrong type.
    InvalidArgumentError
        Bad ``workers``, or every point of the grid refused before any solve
        (:func:`check_points`).
    SweepError
        The directory is locked by another sweep or holds another grid.
    """
    if not isinstance(spec, SweepSpec):
        raise TypeError(f"spec={spec!r}; expected a rabbit_pin.SweepSpec")
    if not isinstance(output, (str, os.PathLike)):
        raise TypeError(f"output={output!r}; expected the sweep's directory (a path)")
    if executor is not None and not isinstance(executor, Executor):
        raise TypeError(f"executor={executor!r}; expected a concurrent.futures.Executor or None")
    if progress is not None and not callable(progress):
        raise TypeError(f"progress={progress!r}; expected a callable(done, failed, total, eta)")
    check_workers(workers)
    check_points(spec)
    out = check_output_dir(output, "the sweep")
    check_kind(out, "sweep", "the sweep")
    with locked(out):
        check_grid(spec, out)
        write_atomically(
            out / "sweep.json", json.dumps({"axes": spec.axes, **spec.settings()}, indent=1) + "\n"
        )
        return _run(spec, out, executor, workers, progress)


def check_points(spec: SweepSpec) -> dict[tuple, str]:
    """Why each point of the grid that no motion can satisfy is refused (point key -> reason),
    by the checks climb makes before any solve (:func:`~rabbit_pin.postures.stair_problem`:
    stairs the robot cannot stand on, :func:`~rabbit_pin.feasibility.check_feasible`). Those points
    become failed rows with that reason; a grid whose every point is refused is refused.

    Raises
    ------
    InvalidArgumentError
        Every point is refused (the message gives one and its reason).
    RabbitPinError
        The robot cannot be loaded.
    """
    from ..feasibility import check_feasible
    from ..model import load_biped

    robot = load_biped(spec.robot)
    settings = spec.settings()
    stairs: dict[tuple, object] = {}  # (rise, tread) -> a problem built for them
    refused = {}
    for p in spec.points():
        key = (p["rise"], p["tread"])
        try:
            if key in stairs:  # the stairs were checked: the duration and mu are left
                base = stairs[key]
                problem = base.with_(
                    duration=p["duration"], limits=replace(base.limits, mu=p["mu"])
                )
                check_feasible(problem, robot)
            else:
                problem = point_problem(p, settings, robot)
                check_feasible(problem, robot)
                stairs[key] = problem
        except InvalidArgumentError as exc:
            refused[point_key(p)] = str(exc)
    if refused and len(refused) == len(spec.points()):
        p = spec.points()[0]
        where = ", ".join(f"{a} {p[a]:g}" for a in AXES)
        raise InvalidArgumentError(
            f"every point of the grid is refused before any solve; at {where}: "
            f"{refused[point_key(p)]}"
        )
    return refused


def _refine(spec, out: Path, done: dict, executor, settings) -> None:
    """The refinement pass (:mod:`rabbit_pin.sweep.refine`), once: its rows replace the first
    pass's in ``done`` and are written to DIR/refined.jsonl in one atomic write."""
    path = out / REFINED_NAME
    if not path.exists():
        try:
            rows = refine(spec, done, executor, settings, solve_point, out)
        except BrokenProcessPool as exc:
            raise SweepError(
                f"a worker process died in the refinement pass ({exc}); every point is "
                f"recorded in {out / 'rows.jsonl'}: rerun the same command to refine"
            ) from None
        for row in rows:
            solution = row.pop("solution", None)
            if solution is not None:
                _save_point(out, row, solution)
        write_atomically(path, "".join(json.dumps(r) + "\n" for r in rows))
    done.update(read_rows(path, last=True))


def _run(spec, out, executor, workers, progress) -> list[dict]:
    path = out / "rows.jsonl"
    _drop_partial_line(path)
    done = read_rows(path)
    total = len(spec.points())
    own = executor is None
    if own:
        executor = ProcessPoolExecutor(  # no more processes than chains to run in parallel
            max_workers=min(workers or os.cpu_count() or 1, len(spec.chains())),
            initializer=die_with_parent,
        )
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
            init = neighbour_start(out, prev) if prev and prev.get("success") else None
            fut = executor.submit(solve_point, chain[0], settings, init)
            pending[fut] = chain

    def report():
        if progress is not None:
            n = len(done)
            failed = sum(not r["success"] for r in done.values())
            per_point = (time.perf_counter() - started) / n_new if n_new else float("nan")
            progress(n, failed, total, per_point * (total - n))

    finished = False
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
        _refine(spec, out, done, executor, settings)
        finished = True
    finally:
        if own and finished:
            executor.shutdown(wait=False, cancel_futures=True)
        elif own:  # Ctrl-C or an error: the running points are of no use, end their workers
            stop_workers(executor)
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
