"""Issue #14, sweeps: workers die with a killed driver, one sweep per directory (locked), one
grid per directory, a bounded grid, and point files written atomically."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rabbit_pin.cli import EXIT_BAD_INPUT, main
from rabbit_pin.errors import InvalidArgumentError, SweepError
from rabbit_pin.sweep import (
    MAX_POINTS,
    SweepSpec,
    check_grid,
    locked,
    parse_range,
    point_dir,
    run_sweep,
)
from rabbit_pin.sweep.driver import _save_point

REPO = Path(__file__).resolve().parent.parent


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _is_worker(pid: int) -> bool:
    """A pool worker, not multiprocessing's resource tracker."""
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False
    return b"resource_tracker" not in cmd


def _session(sid: int) -> list[int]:
    """Processes of the session ``sid`` (the driver was started as its leader)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) == sid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _env() -> dict:
    return dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )


def _one_line(err: str, *words: str) -> None:
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ": error: " in ln]
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], lines[0]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc and PR_SET_PDEATHSIG")
def test_workers_die_with_a_killed_driver(tmp_path):
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )
    argv = ["sweep", "--rise", "0.10:0.20:3", "--duration", "0.5:0.6:2", "--workers", "2"]
    driver = subprocess.Popen(
        [sys.executable, "-m", "rabbit_pin.cli", *argv, "-o", "s", "--quiet"],
        cwd=tmp_path,
        env=env,
        start_new_session=True,  # as with setsid: no signal from the test's terminal
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(workers) < 2:
            assert driver.poll() is None, "the sweep ended before its workers started"
            workers = [c for c in _children(driver.pid) if _is_worker(c)]
            time.sleep(0.2)
        assert len(workers) >= 2, workers
        time.sleep(1.0)  # the workers are solving
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait(timeout=30)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.2)
        assert not [w for w in workers if _alive(w)], "workers outlived their driver"
        # nor any process they started (a pool of starts inside a worker would be orphaned)
        time.sleep(1.0)
        orphans = [p for p in _session(driver.pid) if _alive(p)]
        assert not orphans, f"processes of the sweep outlived it: {orphans}"
    finally:
        if driver.poll() is None:
            driver.kill()
        for w in {*workers, *_session(driver.pid)}:  # only the processes this test started
            if _alive(w):
                os.kill(w, signal.SIGKILL)


def test_a_second_sweep_into_a_locked_directory_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "s"
    out.mkdir()
    with locked(out):  # a sweep is running into s/
        assert main(["sweep", "-o", "s", "--quiet"]) == EXIT_BAD_INPUT
        _one_line(capsys.readouterr().err, "another sweep", f"pid {os.getpid()}")
        with pytest.raises(SweepError, match="another sweep"):
            run_sweep(SweepSpec(), out)
    assert not (out / "rows.jsonl").exists()
    with locked(out):  # released: it can be taken again
        pass


def test_a_different_grid_into_a_sweep_directory_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "s"
    out.mkdir()
    spec = SweepSpec(axes={"rise": parse_range("0.1:0.2:3", "rise")})
    (out / "sweep.json").write_text(json.dumps({"axes": spec.axes, **spec.settings()}))
    (out / "atlas.csv").write_text("the first grid's atlas\n")
    check_grid(spec, out)  # the same grid: resumes
    check_grid(SweepSpec(axes=spec.axes, timeout=10.0), out)  # a timeout is no other grid
    with pytest.raises(SweepError, match="another grid.*axes"):
        check_grid(SweepSpec(axes={"rise": [0.1, 0.2]}), out)
    with pytest.raises(SweepError, match="maxiter"):
        check_grid(SweepSpec(axes=spec.axes, maxiter=5), out)
    assert main(["sweep", "--rise", "0.1:0.3:3", "-o", "s", "--quiet"]) == EXIT_BAD_INPUT
    _one_line(capsys.readouterr().err, "another grid", "rerun that sweep")
    assert (out / "atlas.csv").read_text() == "the first grid's atlas\n"


def test_the_grid_is_bounded_before_it_is_built():
    with pytest.raises(InvalidArgumentError, match="at most 10000 points"):
        parse_range("0.1:0.2:100000000", "rise")
    axes = {"rise": [0.1] * 101, "duration": [0.5] * 100}
    with pytest.raises(InvalidArgumentError, match=f"10100 points.*at most {MAX_POINTS}"):
        SweepSpec(axes=axes)


def test_save_point_writes_atomically_and_warns_on_failure(tmp_path, capsys):
    row = {"rise": 0.2, "tread": 0.4, "duration": 0.5, "mu": 0.69}
    _save_point(tmp_path, row, {"format": "rabbit_pin.solution/1"})
    folder = tmp_path / point_dir(row)
    assert json.loads((folder / "solution.json").read_text())["format"] == "rabbit_pin.solution/1"
    assert sorted(p.name for p in folder.iterdir()) == ["solution.json"]  # no temporary left
    blocked = tmp_path / "blocked"
    blocked.write_text("a file where the points folder would go")
    _save_point(blocked, row, {})
    assert "warning: cannot save" in capsys.readouterr().err


def test_workers_get_the_parent_death_signal():
    """The initializer itself: PR_GET_PDEATHSIG reads back SIGKILL (Linux)."""
    if not sys.platform.startswith("linux"):
        pytest.skip("Linux only")
    code = (
        "import ctypes, signal; from rabbit_pin.sweep import die_with_parent; die_with_parent();"
        "v = ctypes.c_int(); ctypes.CDLL(None).prctl(2, ctypes.byref(v), 0, 0, 0);"
        "print(v.value == signal.SIGKILL)"
    )
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert r.stdout.strip() == "True", r.stderr


def test_run_sweep_refuses_nonsense_arguments(tmp_path):
    with pytest.raises(InvalidArgumentError, match="workers=0"):
        run_sweep(SweepSpec(), tmp_path / "s", workers=0)
    with pytest.raises(InvalidArgumentError, match="maxiter=0"):
        SweepSpec(maxiter=0)
    assert not (tmp_path / "s").exists()


def test_damaged_rows_are_solved_again_not_a_traceback(tmp_path):
    from rabbit_pin.sweep import read_rows

    path = tmp_path / "rows.jsonl"
    good = {"rise": 0.2, "tread": 0.4, "duration": 0.5, "mu": 0.69, "success": True}
    path.write_bytes(b"[1, 2]\n\xff\xfe garbage\n" + json.dumps(good).encode() + b"\n{}\n")
    assert list(read_rows(path).values()) == [good]


def test_atlas_readers_and_writers_refuse_in_one_line(tmp_path):
    from rabbit_pin.sweep import plot_atlas, read_table

    with pytest.raises(SweepError, match="no such file"):
        read_table(tmp_path / "atlas.csv")
    (tmp_path / "atlas.csv").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(SweepError, match="not a readable atlas.csv"):
        read_table(tmp_path / "atlas.csv")
    with pytest.raises(InvalidArgumentError, match="expected two of"):
        plot_atlas(SweepSpec(), [], tmp_path / "atlas.png", ("rise", "height"))


#: The first of two sweeps, a real one that holds its lock until the test lets it go: its
#: points are not solved before ``GO`` (argv[1]) exists, so it cannot finish (and release the
#: lock) before the second sweep has tried to take it.
GATED_SWEEP = """
import sys, time
from pathlib import Path
import rabbit_pin.sweep.driver as driver
from rabbit_pin.cli import main

go, run = Path(sys.argv[1]), driver._run
deadline = time.monotonic() + 300


def gated(*args, **kwargs):
    while not go.exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    return run(*args, **kwargs)


driver._run = gated
sys.exit(main(sys.argv[2:]))
"""


def _wait_for(condition, what: str, proc: subprocess.Popen, seconds: float = 120.0) -> None:
    """Wait until ``condition()`` holds (an event, polled): fail if ``proc`` ends first or
    nothing happens within ``seconds`` (a hang, not a timing assumption)."""
    deadline = time.monotonic() + seconds
    while not condition():
        assert proc.poll() is None, f"the first sweep ended before {what}"
        assert time.monotonic() < deadline, f"no {what} within {seconds:g} s"
        time.sleep(0.05)


@pytest.mark.slow
def test_two_sweep_processes_into_one_directory(tmp_path):
    """The second of two real sweeps into the same directory is refused while the first runs;
    the first, let go afterwards, finishes its grid. Synchronized on events (the first's lock
    file naming it, then a gate file), so the outcome does not depend on the machine's load."""
    sweep = ["sweep", "--duration", "0.5", "--workers", "1", "-o", "s", "--quiet"]
    go = tmp_path / "go"
    first = subprocess.Popen(
        [sys.executable, "-c", GATED_SWEEP, str(go), *sweep],
        cwd=tmp_path,
        env=_env(),
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        lock = tmp_path / "s" / ".lock"
        _wait_for(
            lambda: lock.exists() and f"pid {first.pid}" in lock.read_text(), "its lock", first
        )
        second = subprocess.run(
            [sys.executable, "-m", "rabbit_pin.cli", *sweep],
            cwd=tmp_path,
            env=_env(),
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert second.returncode == EXIT_BAD_INPUT
        _one_line(second.stderr, "another sweep", f"pid {first.pid}")
        assert not (tmp_path / "s" / "rows.jsonl").exists()  # neither has solved a point
        go.touch()
        _, err = first.communicate(timeout=300)
        assert first.returncode == 0, err
        from rabbit_pin.sweep import read_table

        assert len(read_table(tmp_path / "s" / "atlas.csv")) == 1
    finally:
        if first.poll() is None:
            os.kill(first.pid, signal.SIGKILL)  # its workers die with it
        first.wait(timeout=30)
