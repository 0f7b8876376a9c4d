"""Issue #29, files: nothing lost, nothing mixed. Only files a run of the package wrote (its
manifest, rabbit_pin/outputs/) are replaced; a step run and a sweep never write into each
other's folder; a killed run's staging folder is removed by the next run; two runs into one
folder at once: the second is refused at once.

CLI cases run the real ``rabbit-pin`` (a subprocess) or ``main([...])`` in a temporary
directory and check the exit status, the one-line message, no traceback and the files before
and after. A refusal comes before the solve (``solve`` is replaced by a function that fails
the test if it runs).
"""

from __future__ import annotations

import importlib
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from helpers import FAST
from test_outputs import REPO, cli, one_error_line, snapshot

import rabbit_pin as rp
from rabbit_pin.cli import EXIT_BAD_INPUT, EXIT_FAILED, main
from rabbit_pin.errors import OutputError, SweepError
from rabbit_pin.outputs import (
    MANIFEST_NAME,
    RunDirectory,
    is_ours,
    locked_directory,
    read_manifest,
    record_files,
    remove_stale_stages,
    start_token,
)


@pytest.fixture
def no_solve(monkeypatch):
    """Fail the test if a solve starts (every refusal here comes before it)."""
    solve_module = importlib.import_module("rabbit_pin.solver.driver")

    def solve(*a, **k):
        raise AssertionError("the solve ran before the output was refused")

    monkeypatch.setattr(solve_module, "solve", solve)


def _env() -> dict:
    return dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )


# ------------------------------------------------------------------ the user's own files
def test_the_issue_case_keeps_the_users_report_and_simulation(work):
    """mkdir d; echo mine > d/report.html; echo '{}' > d/simulation.json; rabbit-pin climb -o d"""
    (work / "d").mkdir()
    (work / "d" / "report.html").write_text("mine\n")
    (work / "d" / "simulation.json").write_text("{}\n")
    before = snapshot(work)
    r = cli("climb", "-o", "d", "--starts", "1", cwd=work)
    assert r.returncode == EXIT_BAD_INPUT
    line = one_error_line(
        r.stderr, "d/report.html", "did not write", "(and 1 more: simulation.json)"
    )
    assert "move it away or choose another output" in line
    assert snapshot(work) == before  # nothing deleted, nothing written
    assert "wrote" not in r.stdout


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda p: p.write_text("my own figure"), ("stick.png", "did not write")),
        (lambda p: p.mkdir(), ("stick.png", "a directory")),
        (lambda p: p.symlink_to(p.parent.parent / "elsewhere.png"), ("stick.png", "symbolic link")),
    ],
)
def test_a_run_refuses_what_is_not_its_own_before_the_solve(work, capsys, no_solve, make, words):
    (work / "elsewhere.png").write_text("the user's file elsewhere")
    (work / "run").mkdir()
    make(work / "run" / "stick.png")
    before = snapshot(work)
    assert main(["climb", "-o", "run"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, *words)
    assert snapshot(work) == before
    assert (work / "elsewhere.png").read_text() == "the user's file elsewhere"


def test_a_file_edited_after_the_run_is_kept(work, capsys):
    assert main([*FAST, "-o", "run"]) == EXIT_FAILED
    capsys.readouterr()
    manifest = read_manifest(work / "run")
    assert set(manifest["files"]) == {"solution.json"}
    entry = manifest["files"]["solution.json"]
    data = (work / "run" / "solution.json").read_bytes()
    assert entry["size"] == len(data) and entry["by"] == "walk"
    assert json.loads((work / "run" / MANIFEST_NAME).read_text())["version"] == rp.__version__
    edited = data.replace(b'"message": "', b'"message": "my note: ', 1)
    (work / "run" / "solution.json").write_bytes(edited)
    assert main([*FAST, "-o", "run"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "run/solution.json", "changed since")
    assert (work / "run" / "solution.json").read_bytes() == edited


@pytest.mark.slow
def test_an_unchanged_run_is_replaced_and_its_follow_ups_count_as_its_own(work, capsys):
    """simulate, report and view --html record their files: the next run replaces or removes
    them without a word; the user's notes stay."""
    assert main([*FAST, "-o", "run"]) == EXIT_FAILED
    assert main(["simulate", "run", "--stairs", "1", "--no-poincare", "--quiet"]) in (0, 2)
    assert main(["report", "run"]) == 0
    assert main(["view", "run", "--html", "run/replay.html"]) == 0
    (work / "run" / "notes.txt").write_text("mine")
    capsys.readouterr()
    listed = set(read_manifest(work / "run")["files"])
    assert listed == {"solution.json", "simulation.json", "report.html", "replay.html"}
    assert main([*FAST, "-o", "run"]) == EXIT_FAILED
    out = capsys.readouterr().out
    assert "this run replaces the earlier one" in out
    names = sorted(p.name for p in (work / "run").iterdir())
    assert names == [".lock", MANIFEST_NAME, "notes.txt", "solution.json"]
    assert set(read_manifest(work / "run")["files"]) == {"solution.json"}


def test_a_follow_up_refuses_the_users_file_before_its_work(work, capsys):
    assert main([*FAST, "-o", "run"]) == EXIT_FAILED
    (work / "run" / "simulation.json").write_text('{"mine": true}')
    (work / "run" / "report.html").write_text("my report")
    capsys.readouterr()
    before = snapshot(work)
    assert main(["simulate", "run", "--stairs", "1"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "run/simulation.json", "did not write")
    assert main(["report", "run"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "run/report.html", "did not write")
    assert main(["view", "run", "--html", "run/report.html"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "run/report.html")
    assert main(["simulate", "run", "-o", "run/solution.json", "--stairs", "1"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "is the solution simulated")
    assert snapshot(work) == before


def test_an_older_folder_without_a_manifest(work, capsys, paper):
    """A folder of an older version: its solution (format marker) and Matplotlib figures are
    the package's and replaced; a PNG that is not Matplotlib's is the user's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    old = work / "old"
    old.mkdir()
    earlier = {**paper.to_dict(), "success": False}  # a success would be kept beside the new run
    (old / "solution.json").write_text(json.dumps(earlier))
    fig = plt.figure()
    fig.savefig(old / "torques.png")
    plt.close(fig)
    assert is_ours(old / "torques.png", None) and is_ours(old / "solution.json", None)
    (old / "stick.png").write_bytes(b"\x89PNG\r\n\x1a\n not the package's")
    assert not is_ours(old / "stick.png", None)
    assert main([*FAST, "-o", "old"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "old/stick.png")
    (old / "stick.png").unlink()
    assert main([*FAST, "-o", "old"]) == EXIT_FAILED
    capsys.readouterr()
    names = sorted(p.name for p in old.iterdir())
    assert names == [".lock", MANIFEST_NAME, "solution.json"]  # the old figure removed


def test_a_folder_with_our_figure_but_no_solution_is_the_users(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure()
    fig.savefig(tmp_path / "torques.png")
    plt.close(fig)
    assert not is_ours(tmp_path / "torques.png", None)  # no solution beside it: not a run


@pytest.mark.parametrize(
    "text, words",
    [
        ("garbage", ("not a rabbit_pin run manifest",)),
        (
            json.dumps({"format": "rabbit_pin.run/1", "files": {"../x": {"size": 1}}}),
            ("'../x'", "not a file name"),
        ),
    ],
)
def test_a_damaged_manifest_is_refused_in_one_line(work, capsys, no_solve, text, words):
    (work / "run").mkdir()
    (work / "run" / MANIFEST_NAME).write_text(text)
    (work / "x").write_text("outside")
    before = snapshot(work)
    assert main(["climb", "-o", "run"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, MANIFEST_NAME, *words)
    assert snapshot(work) == before


# ------------------------------------------------------------------ kinds of folders
def _a_sweep(folder: Path) -> None:
    folder.mkdir()
    (folder / "rows.jsonl").write_text('{"rise": 0.2}\n')
    (folder / "sweep.json").write_text("{}")
    (folder / "atlas.csv").write_text("rise\n0.2\n")
    (folder / "report.html").write_text("the atlas page")
    (folder / "points" / "k").mkdir(parents=True)
    (folder / "points" / "k" / "solution.json").write_text("{}")


def test_a_step_run_into_a_sweep_folder_is_refused(work):
    _a_sweep(work / "atlas")
    before = snapshot(work)
    r = cli("climb", "-o", "atlas", "--starts", "1", cwd=work)
    assert r.returncode == EXIT_BAD_INPUT
    one_error_line(r.stderr, "atlas", "holds a sweep (rows.jsonl)", "choose another -o")
    assert snapshot(work) == before


def test_a_step_run_into_a_sweep_point_and_a_simulation_into_a_sweep(
    work, capsys, no_solve, paper, robot
):
    _a_sweep(work / "atlas")
    paper.for_robot(robot).save(work / "run")
    before = snapshot(work)
    assert main(["climb", "-o", "atlas/points/k"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "is a point of the sweep in atlas")
    assert main(["simulate", "run", "-o", "atlas", "--stairs", "1"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "atlas", "holds a sweep", "simulate")
    assert snapshot(work) == before


def test_a_sweep_into_a_step_run_folder_is_refused(work, capsys):
    assert main([*FAST, "-o", "run"]) == EXIT_FAILED
    capsys.readouterr()
    before = snapshot(work)
    r = cli("sweep", "-o", "run", "--quiet", cwd=work)
    assert r.returncode == EXIT_BAD_INPUT
    one_error_line(r.stderr, "run", "holds a step run (solution.json)")
    with pytest.raises(OutputError, match="holds a step run"):
        rp.run_sweep(rp.SweepSpec(), work / "run")
    assert snapshot(work) == before


# ------------------------------------------------------------------ killed runs, two at once
HOLDER = textwrap.dedent(
    """
    import sys, time
    from rabbit_pin.outputs import RunDirectory
    with RunDirectory(sys.argv[1], "climb") as run:
        (run.stage / "solution.json").write_text("half")
        print(run.stage, flush=True)
        time.sleep(600)
    """
)


@pytest.fixture
def holder(work):
    """A process inside a run of work/run (lock held, a staging folder), until killed."""
    proc = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(work / "run")],
        stdout=subprocess.PIPE,
        text=True,
        env=_env(),
    )
    stage = Path(proc.stdout.readline().strip())  # the event: the run is open
    assert stage.is_dir(), "the holder did not open its run"
    yield proc, stage
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=30)


def test_a_second_run_into_the_same_folder_is_refused_at_once(work, holder, capsys, no_solve):
    proc, stage = holder
    assert main(["climb", "-o", "run"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "run", f"another climb (pid {proc.pid})", "wait for it")
    assert stage.is_dir()  # the live run's staging folder is kept
    r = cli("climb", "-o", "run", "--starts", "1", cwd=work)  # the real CLI, too
    assert r.returncode == EXIT_BAD_INPUT
    one_error_line(r.stderr, f"another climb (pid {proc.pid})")
    with pytest.raises(SweepError, match=f"another climb \\(pid {proc.pid}\\)"):
        rp.run_sweep(rp.SweepSpec(), work / "run")


def test_a_killed_runs_staging_folder_is_removed_by_the_next_run(work, holder, capsys):
    proc, stage = holder
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert stage.is_dir()  # kill -9: nothing cleaned up
    assert main([*FAST, "-o", "run"]) == EXIT_FAILED
    capsys.readouterr()
    assert not stage.exists()
    assert not [p for p in (work / "run").iterdir() if p.name.startswith(".run-")]


def test_a_live_staging_folder_is_never_removed(tmp_path):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(600)"])
    try:
        token = start_token(sleeper.pid)
        live = tmp_path / f".run-{sleeper.pid}-{token}-abc"
        reused = tmp_path / f".run-{sleeper.pid}-{token}1-abc"  # same pid, another process
        old = tmp_path / ".run-abcdef"  # an older version's, just made
        for p in (live, reused, old):
            p.mkdir()
        assert remove_stale_stages(tmp_path) == ([reused] if token != "x" else [])
        assert live.is_dir() and old.is_dir()
    finally:
        sleeper.kill()
        sleeper.wait(timeout=30)
    assert remove_stale_stages(tmp_path) == [live]


def test_the_lock_of_a_live_process_is_not_taken(tmp_path):
    with locked_directory(tmp_path, "report"):
        with pytest.raises(OutputError, match=f"another report \\(pid {os.getpid()}\\)"):
            with locked_directory(tmp_path, "climb"):
                pass
    with locked_directory(tmp_path, "climb"):  # released
        assert (tmp_path / ".lock").read_text() == f"climb pid {os.getpid()}\n"


# ------------------------------------------------------------------ a commit that cannot finish
def test_a_file_created_during_the_run_is_kept_and_the_run_set_aside(tmp_path):
    d = tmp_path / "d"
    with RunDirectory(d, "climb") as run:
        run.file("solution.json").write_text('{"success": true}')
        run.file("stick.png").write_text("the run's figure")
        (d / "stick.png").write_text("made by the user during the run")
        with pytest.raises(OutputError, match="stick.png.*nothing was replaced") as err:
            run.commit(True)
    assert (d / "stick.png").read_text() == "made by the user during the run"
    assert not (d / "solution.json").exists()
    kept = next(d.glob("rabbit_pin-unsaved-*"))
    assert str(kept) in str(err.value)
    assert sorted(p.name for p in kept.iterdir()) == ["solution.json", "stick.png"]


def test_a_commit_killed_halfway_leaves_files_that_are_still_the_packages(tmp_path, monkeypatch):
    """The manifest lists the old and the new versions while the files move: a run killed
    between two moves leaves a folder the next run accepts."""
    d = tmp_path / "d"
    with RunDirectory(d, "climb") as run:
        run.file("solution.json").write_text('{"success": true, "n": 1}')
        run.file("stick.png").write_text("figure 1")
        run.commit(True)
    real = os.replace
    moves = []

    def dies_after_one_move(src, dst):
        if Path(str(dst)).parent == d and not Path(str(dst)).name.startswith("."):
            if moves:
                raise KeyboardInterrupt  # killed halfway
            moves.append(dst)
        return real(src, dst)

    with RunDirectory(d, "climb") as run:
        run.file("solution.json").write_text('{"success": true, "n": 2}')
        run.file("stick.png").write_text("figure 2")
        monkeypatch.setattr(os, "replace", dies_after_one_move)
        with pytest.raises(KeyboardInterrupt):
            run.commit(True)
        monkeypatch.setattr(os, "replace", real)
    assert (d / "stick.png").read_text() == "figure 2"  # moved
    assert json.loads((d / "solution.json").read_text())["n"] == 1  # not yet
    manifest = read_manifest(d)
    assert all(is_ours(d / n, manifest) for n in ("stick.png", "solution.json"))
    with RunDirectory(d, "climb") as run:  # the next run is not refused
        run.file("solution.json").write_text('{"success": true, "n": 3}')
        run.commit(True)
    assert sorted(p.name for p in d.iterdir()) == [".lock", MANIFEST_NAME, "solution.json"]


def test_record_files_adopts_an_older_folders_files(tmp_path, paper):
    (tmp_path / "solution.json").write_text(json.dumps(paper.to_dict()))
    (tmp_path / "report.html").write_text("<html><title>rabbit_pin rabbit: ...</title>")
    (tmp_path / "replay.html").write_text("a replay")
    record_files(tmp_path, [tmp_path / "replay.html"], "view")
    assert set(read_manifest(tmp_path)["files"]) == {"solution.json", "report.html", "replay.html"}


def test_unicode_and_spaces_in_the_output_folder(work, capsys):
    name = "résultats été ☃"
    assert main([*FAST, "-o", name]) == EXIT_FAILED
    assert main([*FAST, "-o", name]) == EXIT_FAILED  # its own run: replaced
    capsys.readouterr()
    assert set(read_manifest(work / name)["files"]) == {"solution.json"}


def test_a_read_only_folder_is_refused_before_the_solve(work, capsys, no_solve):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    (work / "ro").mkdir()
    (work / "ro").chmod(0o500)
    try:
        assert main(["climb", "-o", "ro"]) == EXIT_BAD_INPUT
        one_error_line(capsys.readouterr().err, "ro", "cannot write")
    finally:
        (work / "ro").chmod(0o700)


def test_links_where_the_lock_or_a_staging_folder_would_be(work, capsys, no_solve):
    """A symbolic link named .lock is refused (never followed); one named like a staging
    folder is never removed, nor what it points at."""
    (work / "target").mkdir()
    (work / "target" / "keep.txt").write_text("mine")
    (work / "run").mkdir()
    (work / "run" / ".lock").symlink_to(work / "target" / "keep.txt")
    before = snapshot(work)
    assert main(["climb", "-o", "run"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "run/.lock", "lock file", "not a regular file")
    assert snapshot(work) == before
    (work / "run" / ".lock").unlink()
    (work / "run" / ".run-1-2-linked").symlink_to(work / "target")
    assert remove_stale_stages(work / "run") == []
    assert (work / "target" / "keep.txt").read_text() == "mine"


def test_a_directory_where_simulation_json_is_expected(work, capsys, paper, robot):
    paper.for_robot(robot).save(work / "run")
    (work / "run" / "simulation.json").mkdir()
    assert main(["view", "run", "--simulation", "--html", "x.html"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "run/simulation.json", "is a directory")
    assert main(["simulate", "run", "--stairs", "1"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "run/simulation.json", "a directory")
    assert not (work / "x.html").exists()


def test_a_folder_removed_during_the_run_is_one_error(tmp_path):
    import shutil

    d = tmp_path / "d"
    with pytest.raises(OutputError, match="cannot move this run's files in"):
        with RunDirectory(d, "climb") as run:
            run.file("solution.json").write_text('{"success": true}')
            shutil.rmtree(d)
            run.commit(True)
