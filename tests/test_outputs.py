"""Issue #14, results lost or mixed: every output path is checked before the work, a directory
holds one run (staged, then moved in), a failure never replaces an earlier success, and a
simulation folder can be moved.

The CLI runs for real (``main([...])`` in-process, a few as a subprocess) in a temporary
directory; each case checks the exit status, the one-line message, and the files before/after.
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import FAST, FAST_FAILURE

from rabbit_pin.cli import EXIT_BAD_INPUT, EXIT_FAILED, get_argument_parser, main
from rabbit_pin.errors import OutputError
from rabbit_pin.outputs import (
    FAILED_NAME,
    RunDirectory,
    check_output_dir,
    check_output_file,
    record_files,
)

REPO = Path(__file__).resolve().parent.parent
#: A solve that fails fast (one iteration), with what it writes.


def cli(*argv: str, cwd: Path) -> subprocess.CompletedProcess:
    """The real ``rabbit-pin`` in a subprocess, this checkout first on the path."""
    path = os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    env = dict(os.environ, PYTHONPATH=path)
    return subprocess.run(
        [sys.executable, "-m", "rabbit_pin.cli", *argv],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative name -> bytes)."""
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def one_error_line(err: str, *words: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err
    errors = [ln for ln in lines if ": error: " in ln]
    assert len(errors) == 1, err
    for w in words:
        assert w in errors[0], errors[0]
    return errors[0]


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.txt").write_text("my notes\n")
    (tmp_path / "existing.json").write_text('{"mine": true}\n')
    return tmp_path


# ------------------------------------------------------------------ outputs before the solve
@pytest.mark.parametrize(
    "target, words",
    [
        ("notes.txt", ("notes.txt", "not a directory")),
        ("existing.json", ("existing.json", "not a directory")),
        ("new.json", ("new.json", "names a file", "expected a directory")),
        ("/proc/x", ("/proc/x", "cannot create")),
    ],
)
def test_a_step_refuses_an_unusable_output_before_solving(work, capsys, monkeypatch, target, words):
    solve_module = importlib.import_module("rabbit_pin.solver.driver")

    def no_solve(*a, **k):
        raise AssertionError("the solve ran before the output was checked")

    monkeypatch.setattr(solve_module, "solve", no_solve)
    before = snapshot(work)
    assert main(["walk", "-o", target]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, *words)
    assert snapshot(work) == before  # notes.txt and existing.json untouched, nothing created


def test_unusable_outputs_in_a_subprocess_are_one_line(work):
    r = cli("walk", "-o", "notes.txt", cwd=work)
    assert r.returncode == EXIT_BAD_INPUT
    one_error_line(r.stderr, "notes.txt")
    assert (work / "notes.txt").read_text() == "my notes\n"
    r = cli("sweep", "-o", "notes.txt", cwd=work)
    assert r.returncode == EXIT_BAD_INPUT
    one_error_line(r.stderr, "notes.txt", "not a directory")


def test_html_outputs_are_checked_before_the_work(work, capsys):
    assert main(["walk", "--html", "notes.txt", "-o", "run"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "notes.txt", ".html")
    assert main(["walk", "--html", "notes.txt/replay.html", "-o", "run"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "notes.txt", "not a directory", "cannot write")
    assert not (work / "run" / "solution.json").exists()


def test_simulate_and_sweep_check_their_outputs_first(work, capsys, tmp_path):
    # a folder with a (failed) solution to simulate
    assert main([*FAST, "-o", "run"]) == EXIT_FAILED
    capsys.readouterr()
    before = snapshot(work)
    assert main(["simulate", "run", "-o", "notes.txt", "--stairs", "1"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "notes.txt", "not a directory")
    assert main(["simulate", "run", "-o", "/proc/x/sim.json", "--stairs", "1"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "/proc/x")
    assert main(["sweep", "-o", "existing.json"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "existing.json")
    assert main(["report", "run", "--html", "notes.txt"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "notes.txt")
    assert main(["view", "run", "--html", "notes.txt"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "notes.txt")
    assert snapshot(work) == before


def test_output_checks_as_functions(tmp_path):
    f = tmp_path / "f.txt"
    f.write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        check_output_dir(f)
    with pytest.raises(OutputError, match="names a file"):
        check_output_dir(tmp_path / "new.json")
    assert check_output_dir(tmp_path / "a" / "b").is_dir()
    with pytest.raises(OutputError, match="is a directory"):
        check_output_file(tmp_path, "--html", (".html",))
    with pytest.raises(OutputError, match="ending in .html"):
        check_output_file(f, "--html", (".html",))
    assert check_output_file(tmp_path / "r.html", "--html", (".html",)) == tmp_path / "r.html"


# ------------------------------------------------------------------ one run per directory
def _as_written_by_a_run(folder: Path, *names: str) -> None:
    """Record hand-written files in the folder's manifest, as a run would have written them
    (a file the package did not write is never replaced: tests/test_output_safety.py)."""
    record_files(folder, [folder / n for n in names], "test")


def _mark_success(folder: Path) -> bytes:
    """Turn a folder's solution.json into a successful one (the policy reads its verdict)."""
    path = folder / "solution.json"
    d = json.loads(path.read_text())
    d["success"] = True
    path.write_text(json.dumps(d))
    _as_written_by_a_run(folder, "solution.json")
    return path.read_bytes()


def test_a_failed_run_does_not_replace_an_earlier_success(work, capsys):
    assert main([*FAST, "-o", "run"]) == EXIT_FAILED
    good = _mark_success(work / "run")
    (work / "run" / "stick.png").write_bytes(b"the good run's figure")
    _as_written_by_a_run(work / "run", "stick.png")
    before = snapshot(work / "run")
    assert main([*FAST_FAILURE, "-o", "run"]) == EXIT_FAILED
    err = capsys.readouterr().err
    assert "kept the earlier successful run" in err and FAILED_NAME in err
    after = snapshot(work / "run")
    after.pop(".rabbit_pin-run.json")  # the manifest now lists solution.failed.json too
    before.pop(".rabbit_pin-run.json")
    assert after["solution.json"] == good
    assert after["stick.png"] == b"the good run's figure"  # no figure of the failure over it
    failed = json.loads(after.pop(FAILED_NAME))
    assert failed["success"] is False
    assert after == before
    assert not [p for p in (work / "run").iterdir() if p.name.startswith(".run-")]


def test_a_new_run_replaces_every_file_of_the_previous_one(work, capsys):
    run = work / "run"
    run.mkdir()
    old = ("solution.json", "torques.png", "stick.png", "simulation.json", "report.html")
    for name in old:
        (run / name).write_text("old run")
    _as_written_by_a_run(run, *old)
    (run / "my_notes.txt").write_text("not a run file")
    assert main([*FAST, "-o", "run"]) == EXIT_FAILED  # the old run was no success: replaced
    assert "this run replaces the earlier one in run" in capsys.readouterr().out
    names = sorted(p.name for p in run.iterdir())
    # no stale figure or simulation (the manifest and the lock are the package's)
    assert names == [".lock", ".rabbit_pin-run.json", "my_notes.txt", "solution.json"]
    assert json.loads((run / "solution.json").read_text())["format"] == "rabbit_pin.solution/1"


def test_an_interrupted_run_leaves_the_directory_as_it_was(work, capsys, monkeypatch):
    plots = importlib.import_module("rabbit_pin.plots")

    run = work / "run"
    run.mkdir()
    old = ("solution.json", "torques.png", "friction.png", "angles.png", "stick.png")
    for name in old:
        (run / name).write_text(f"old {name}")
    _as_written_by_a_run(run, *old)
    before = snapshot(run)

    def interrupted(robot, sol, directory):
        (Path(directory) / "torques.png").write_text("new, half done")
        raise KeyboardInterrupt  # Ctrl-C after solution.json is written

    monkeypatch.setattr(plots, "write_figures", interrupted)
    assert main([*FAST_FAILURE, "-o", "run"]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert snapshot(run) == {**before, ".lock": (run / ".lock").read_bytes()}
    # no staging folder left
    assert sorted(p.name for p in run.iterdir()) == sorted([*before, ".lock"])


def test_run_directory_commit_and_discard(tmp_path):
    with RunDirectory(tmp_path / "d") as run:
        run.file("solution.json").write_text('{"success": true}')
        run.file("stick.png").write_text("png")
        assert not (tmp_path / "d" / "solution.json").exists()  # staged, not yet in
        paths = run.commit(True)
    assert sorted(p.name for p in paths) == ["solution.json", "stick.png"]
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == [
        ".lock",
        ".rabbit_pin-run.json",
        "solution.json",
        "stick.png",
    ]
    with RunDirectory(tmp_path / "d") as run:
        run.file("solution.json").write_text('{"success": false}')
        assert [p.name for p in run.commit(False)] == [FAILED_NAME]
    assert (tmp_path / "d" / "solution.json").read_text() == '{"success": true}'


def test_help_shows_the_default_output_and_what_a_second_run_does():
    text = get_argument_parser()._subparsers._group_actions[0].choices["climb"].format_help()
    flat = " ".join(text.split())
    assert "(default out)" in flat and "solution.failed.json" in flat


# ------------------------------------------------------------------ a moved simulation folder
def test_a_moved_simulation_folder_still_finds_its_solution(work, capsys):
    from rabbit_pin.simulate import read_simulation

    assert main([*FAST, "-o", "run"]) == EXIT_FAILED
    assert main(["simulate", "run", "--stairs", "1", "--no-poincare"]) == 0
    capsys.readouterr()
    stored = json.loads((work / "run" / "simulation.json").read_text())["solution"]
    assert not Path(stored).is_absolute()
    shutil.move(work / "run", work / "moved")
    data, solution = read_simulation(work / "moved")
    assert solution == (work / "moved" / "solution.json").resolve()
    assert main(["view", "moved", "--simulation", "--html", "replay.html"]) == 0
    assert (work / "replay.html").stat().st_size > 10_000


def test_library_writers_check_their_paths(tmp_path):
    """The public writers refuse an unusable path in one line too (not FileExistsError)."""
    from rabbit_pin.simulate import write_simulation
    from rabbit_pin.solution import Solution

    blocker = tmp_path / "notes.txt"
    blocker.write_text("mine")
    with pytest.raises(OutputError, match="not a directory"):
        Solution.save(None, blocker)  # the path is checked before the solution is read
    with pytest.raises(OutputError, match="not a directory"):
        write_simulation(blocker, "rabbit", [], [], {})
    assert blocker.read_text() == "mine"
