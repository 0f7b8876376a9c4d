"""Parameter sweeps (``rabbit_pin.sweep``): the grid, local processes against a Dask
LocalCluster, kill and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

import rabbit_pin.sweep.driver
from rabbit_pin.cli import main
from rabbit_pin.errors import InvalidArgumentError
from rabbit_pin.sweep import (
    AXES,
    RUN_COLUMNS,
    SweepSpec,
    parse_range,
    read_rows,
    read_table,
    run_sweep,
)

GRID = ["--rise", "0.0:0.1:3", "--duration", "0.5:0.6:2", "--solver", "SLSQP"]


def test_ranges_and_chains():
    assert parse_range("0:0.25:11", "rise")[-1] == 0.25
    assert parse_range("0.4", "tread") == [0.4]
    for bad in ("0:1", "a:b:3", "0:1:0", "nan"):
        with pytest.raises(InvalidArgumentError, match="--rise"):
            parse_range(bad, "rise")
    spec = SweepSpec(axes={"rise": [0.0, 0.1], "duration": [0.6, 0.4, 0.5]})
    assert len(spec.points()) == 6
    chains = spec.chains()
    assert len(chains) == 2  # one per stairs
    assert [p["duration"] for p in chains[0]] == [0.4, 0.5, 0.6]  # warm starts along T
    with pytest.raises(InvalidArgumentError, match="axis"):
        SweepSpec(axes={"height": [0.1]})


def _comparable(rows):
    return [{k: v for k, v in r.items() if k not in RUN_COLUMNS} for r in rows]


@pytest.mark.slow
def test_local_and_dask_sweeps_give_the_same_table(tmp_path):
    distributed = pytest.importorskip("distributed")
    local, remote = tmp_path / "local", tmp_path / "dask"
    assert main(["sweep", *GRID, "--workers", "2", "-o", str(local)]) == 0
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        assert (
            main(["sweep", *GRID, "--scheduler", cluster.scheduler_address, "-o", str(remote)]) == 0
        )
    a, b = read_table(local / "atlas.csv"), read_table(remote / "atlas.csv")
    assert len(a) == 6
    assert _comparable(a) == _comparable(b)
    assert any(r["start"] == "warm" for r in a)  # the duration chains were warm-started
    assert (local / "atlas.png").stat().st_size > 10_000


@pytest.mark.slow
def test_a_killed_sweep_resumes_without_losing_or_repeating_rows(tmp_path):
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-c", "from rabbit_pin.cli import run; run()", "sweep", *GRID]
    cmd += ["--workers", "1", "-o", str(out)]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL)
    rows = out / "rows.jsonl"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline:
        if rows.exists() and len(rows.read_text().splitlines()) >= 2:
            break
        assert proc.poll() is None, "the sweep ended before it could be killed"
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)  # driver and worker, mid-sweep
    proc.wait(timeout=30)
    before = list(read_rows(rows).values())  # a half-written last line is not a row
    assert 2 <= len(before) < 6
    assert main(["sweep", *GRID, "--workers", "2", "-o", str(out)]) == 0
    lines = rows.read_text().splitlines()
    after = [json.loads(x) for x in lines]
    keys = [(r["rise"], r["duration"]) for r in after]
    assert len(keys) == len(set(keys)) == 6  # nothing repeated, nothing missing
    assert after[: len(before)] == before  # finished rows kept as they were
    assert len(read_rows(rows)) == 6 and len(read_table(out / "atlas.csv")) == 6


def _fake_solve_point(point, settings, initial=None, refine=None):
    """A made-up row per point (no solve): the sweep's bookkeeping only."""
    return {
        **{a: point[a] for a in AXES},
        "success": True,
        "status": 0,
        "message": "fake",
        "cost": 100.0 * point["rise"] + point["duration"],
        "iterations": 1,
        "start": "warm" if initial is not None else "cold",
        "coefficients": [[point["duration"]]],
        "wall_time": 0.0,
    }


def test_resume_cuts_a_half_written_last_line(tmp_path, monkeypatch):
    """A driver killed mid-write leaves a last line without its newline: the resumed sweep
    cuts it, so no finished row is lost or repeated and every line of rows.jsonl is a row."""
    monkeypatch.setattr(rabbit_pin.sweep.driver, "solve_point", _fake_solve_point)
    spec = SweepSpec(axes={"rise": [0.0, 0.1, 0.2], "duration": [0.5, 0.6]})
    out = tmp_path / "sweep"
    with ThreadPoolExecutor(1) as pool:
        full = run_sweep(spec, out, executor=pool)
    rows = out / "rows.jsonl"
    lines = rows.read_text().splitlines()
    assert len(lines) == 6
    # keep two finished rows and half of the third, with no newline after it
    rows.write_text(lines[0] + "\n" + lines[1] + "\n" + lines[2][: len(lines[2]) // 2])
    assert len(read_rows(rows)) == 2  # the half line is not a row
    with ThreadPoolExecutor(1) as pool:
        again = run_sweep(spec, out, executor=pool)
    text = rows.read_text()
    assert text.endswith("\n")
    after = [json.loads(x) for x in text.splitlines()]  # every line parses
    assert after[:2] == [json.loads(lines[0]), json.loads(lines[1])]
    keys = [(r["rise"], r["duration"]) for r in after]
    assert len(keys) == len(set(keys)) == 6
    assert again == full
    assert len(read_table(out / "atlas.csv")) == 6


def _fake_with_a_bad_point(point, settings, initial=None, refine=None):
    """(0.1, 0.6) lands in a bad optimum from its own starts; warm from a neighbour (the
    refinement's single start) it reaches the neighbour's cost + 1."""
    row = _fake_solve_point(point, settings, initial, refine)
    if (point["rise"], point["duration"]) == (0.1, 0.6):
        assert refine in (None, "start")  # it has a feasible optimum: the start mode
        row["cost"] = 50.0 if refine is None else float(initial[0][0]) * 10 + 1.0
    row["coefficients"] = [[row["cost"] / 10]]
    return row


def test_the_refinement_pass_replaces_a_worse_local_optimum(tmp_path, monkeypatch):
    monkeypatch.setattr(rabbit_pin.sweep.driver, "solve_point", _fake_with_a_bad_point)
    spec = SweepSpec(axes={"rise": [0.0, 0.1, 0.2], "duration": [0.5, 0.6]})
    outs = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        with ThreadPoolExecutor(workers) as pool:
            outs.append(run_sweep(spec, out, executor=pool))
    one, two = outs
    assert one == two  # the pass does not depend on the number of workers
    bad = next(r for r in one if (r["rise"], r["duration"]) == (0.1, 0.6))
    # neighbours: (0.0, 0.6) cost 0.6, (0.2, 0.6) 20.6, (0.1, 0.5) 10.5; cheapest warm: 0.6 + 1
    assert bad["cost"] == pytest.approx(1.6)
    assert bad["start"] == "refined: warm from rise 0, duration 0.6"
    out = tmp_path / "w1"
    refined = [json.loads(x) for x in (out / "refined.jsonl").read_text().splitlines()]
    assert [(r["rise"], r["duration"]) for r in refined] == [(0.1, 0.6)]
    assert len((out / "rows.jsonl").read_text().splitlines()) == 6  # the first pass kept
    table = {(float(r["rise"]), float(r["duration"])): r for r in read_table(out / "atlas.csv")}
    assert float(table[(0.1, 0.6)]["cost"]) == pytest.approx(1.6)
    # a rerun finds every point and the pass done: nothing is solved again
    monkeypatch.setattr(rabbit_pin.sweep.driver, "solve_point", None)
    with ThreadPoolExecutor(1) as pool:
        assert run_sweep(spec, out, executor=pool) == one
