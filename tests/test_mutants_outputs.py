"""The output layer's small contracts that the end-to-end output tests pass by: the atomic
replacement of a file (its mode, no temporary left behind), the manifest's ownership checks,
the commit of a run folder (issue #30's hand-planted
mutation pass; the comments name the mutant each test was written against)."""

from __future__ import annotations

import copy
import json
import os
import shutil
import stat
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

import rabbit_pin as rp
from rabbit_pin.errors import OutputError, SolutionFileError
from rabbit_pin.model import STANCES
from rabbit_pin.outputs import MANIFEST_NAME, RunDirectory, is_ours, read_manifest, record_files
from rabbit_pin.outputs import run as run_module
from rabbit_pin.outputs.lock import (
    LEGACY_STAGE_AGE,
    STAGE_PREFIX,
    process_alive,
    remove_stale_stages,
    start_token,
)
from rabbit_pin.outputs.manifest import FAILED_NAME, check_replaceable, write_manifest
from rabbit_pin.outputs.paths import replace_with
from rabbit_pin.simulate.files import (
    SIMULATION_FORMAT,
    check_simulated_solution,
    read_simulation,
    write_simulation,
)


def test_replace_with_leaves_an_ordinary_readable_file(tmp_path):
    """A file written through replace_with has the mode of an ordinary file (0644: readable by
    others, e.g. a web server serving a report), not mkstemp's private 0600, whether it is new
    or replaces one."""
    target = tmp_path / "report.html"
    replace_with(target, lambda tmp: tmp.write_text("<html></html>"))
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o644
    replace_with(target, lambda tmp: tmp.write_text("<html>2</html>"))
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o644
    assert target.read_text() == "<html>2</html>"
    # U11 (chmod dropped)


def test_replace_with_that_fails_leaves_the_old_file_and_no_temporary(tmp_path):
    """A write that raises leaves the file as it was and no temporary file in the folder."""
    target = tmp_path / "solution.json"
    target.write_text("old")

    def broken(tmp):
        tmp.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        replace_with(target, broken)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["solution.json"]
    # U12 (the temporary file left on failure)


def _run(folder, files, success=True):
    """A step run into ``folder`` writing ``files`` (name -> text), committed."""
    with RunDirectory(folder, "climb") as run:
        for name, text in files.items():
            run.file(name).write_text(text)
        return run.commit(success)


def _solution(success=True):
    return json.dumps({"format": "rabbit_pin.solution/1", "success": success})


def test_a_listed_file_changed_to_the_same_size_is_not_the_packages(tmp_path):
    """The manifest lists a file with its size and hash: a file edited since to other bytes of
    the same size is not the package's any more (the run refuses to replace it)."""
    _run(tmp_path, {"solution.json": _solution(), "torques.png": "AAAA"})
    assert is_ours(tmp_path / "torques.png", read_manifest(tmp_path))
    (tmp_path / "torques.png").write_text("BBBB")
    assert not is_ours(tmp_path / "torques.png", read_manifest(tmp_path))
    with pytest.raises(OutputError, match="torques.png"):
        _run(tmp_path, {"solution.json": _solution()})
    # U1 (the size trusted, the hash not checked)


def test_a_manifest_write_that_fails_leaves_the_previous_manifest(tmp_path, monkeypatch):
    """Writing the manifest goes through a temporary file and a rename: a write that fails
    half-way (a full disk) leaves the previous manifest whole and readable."""
    _run(tmp_path, {"solution.json": _solution(), "torques.png": "AAAA"})
    before = read_manifest(tmp_path)
    real = Path.write_text

    def half(self, text, *args, **kwargs):
        if Path(MANIFEST_NAME).stem in self.name:  # the manifest or its temporary file
            real(self, text[: len(text) // 2], *args, **kwargs)
            raise OSError(28, "No space left on device")
        return real(self, text, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", half)
    with pytest.raises(OSError):
        write_manifest(tmp_path, {}, None)
    monkeypatch.undo()
    assert read_manifest(tmp_path) == before
    # U2 (the manifest written in place)


def test_a_run_file_name_is_guarded_in_any_folder(tmp_path):
    """A follow-up writing a run file (report.html) into a folder that is not a step run's
    must not replace a file of that name the package did not write; any other file of a step
    run's folder is guarded as well."""
    (tmp_path / "report.html").write_text("the user's own report")
    with pytest.raises(OutputError, match="report.html"):
        check_replaceable(tmp_path / "report.html", "report")
    step = tmp_path / "run"
    _run(step, {"solution.json": _solution()})
    (step / "notes.txt").write_text("the user's notes")
    with pytest.raises(OutputError, match="notes.txt"):
        check_replaceable(step / "notes.txt", "replay")
    check_replaceable(tmp_path / "other.html", "report")  # nothing there: fine
    # U3 (run file name and step folder both needed)


def test_record_files_drops_the_entries_of_files_that_are_gone(tmp_path):
    """Recording a follow-up's file rewrites the manifest without the entries of listed files
    that no longer exist (a figure the user deleted)."""
    _run(tmp_path, {"solution.json": _solution(), "torques.png": "AAAA"})
    (tmp_path / "torques.png").unlink()
    (tmp_path / "report.html").write_text("<title>rabbit_pin</title>")
    record_files(tmp_path, [tmp_path / "report.html"], "report")
    files = read_manifest(tmp_path)["files"]
    assert set(files) == {"solution.json", "report.html"}
    # U4 (entries of deleted files kept)


def test_a_failed_run_into_an_empty_folder_writes_its_solution_as_solution_json(tmp_path):
    """Only a failed run beside an earlier success keeps its solution as solution.failed.json;
    into an empty folder it is solution.json, with the run's other files."""
    out = _run(tmp_path / "new", {"solution.json": _solution(False), "torques.png": "A"}, False)
    assert sorted(p.name for p in out) == ["solution.json", "torques.png"]
    assert not (tmp_path / "new" / FAILED_NAME).exists()
    # U8


def test_the_commit_moves_solution_json_in_last(tmp_path, monkeypatch):
    """A reader that sees the new solution.json sees the run's other files too: the commit
    moves solution.json into the folder after every other file."""
    moved = []
    real = os.replace

    def spy(src, dst):
        if STAGE_PREFIX in str(src):
            moved.append(Path(dst).name)
        return real(src, dst)

    monkeypatch.setattr(run_module.os, "replace", spy)
    names = ["angles.png", "solution.json", "stick.png", "torques.png", "zz.txt"]
    _run(tmp_path, {n: "x" if n != "solution.json" else _solution() for n in names})
    assert sorted(moved) == sorted(names) and moved[-1] == "solution.json"
    # U9 (solution.json not moved last)


def test_a_commit_interrupted_half_way_leaves_the_folder_usable(tmp_path, monkeypatch):
    """A commit that stops after moving some files in (the folder made read-only, the process
    killed) must not make those files foreign: the manifest lists the run's files as pending
    before any move, so the next run into the folder proceeds."""
    _run(tmp_path, {"solution.json": _solution(), "torques.png": "AAAA"})
    real = os.replace

    def fail_on_solution(src, dst):
        if STAGE_PREFIX in str(src) and Path(dst).name == "solution.json":
            raise OSError(30, "Read-only file system")
        return real(src, dst)

    monkeypatch.setattr(run_module.os, "replace", fail_on_solution)
    with pytest.raises(OutputError, match="cannot move"):
        _run(tmp_path, {"solution.json": _solution(), "torques.png": "BBBBBB"})
    monkeypatch.undo()
    assert (tmp_path / "torques.png").read_text() == "BBBBBB"  # moved in before the failure
    _run(tmp_path, {"solution.json": _solution(), "torques.png": "CC"})  # not refused
    assert (tmp_path / "torques.png").read_text() == "CC"
    # U10 (the pending entries not written before the moves)


# ------------------------------------------------------------- solution.json on load
@pytest.fixture(scope="module")
def solved(robot):
    """solution.json's content of the default climb solved from its first start alone."""
    sol = rp.solve(rp.stair_problem(robot), robot, starts=1, workers=1)
    assert sol.success, sol.message
    return sol.to_dict()


def _load(tmp_path, d):
    path = tmp_path / "solution.json"
    path.write_text(json.dumps(d))
    return rp.Solution.load(path)


def test_a_success_with_an_unknown_max_violation_is_refused(solved, tmp_path):
    """success true needs max_violation <= the tolerance: a NaN max_violation (no verdict) is
    refused like a large one."""
    d = copy.deepcopy(solved)
    d["metrics"]["max_violation"] = float("nan")
    with pytest.raises(SolutionFileError, match="max_violation"):
        _load(tmp_path, d)
    # U13 (v > tol lets NaN through)


def test_the_times_of_a_failed_solve_in_time_must_be_in_order(solved, tmp_path):
    """Only a failed solve in the phase may have times that run back; a failed solve in time
    with two times swapped is refused."""
    d = copy.deepcopy(solved)
    d["success"] = False
    d["t"][1], d["t"][2] = d["t"][2], d["t"][1]
    with pytest.raises(SolutionFileError, match="decreases somewhere"):
        _load(tmp_path, d)
    # U14 (the order checked only for successes in time)


def test_a_wall_time_of_zero_is_accepted(solved, tmp_path):
    """wall_time must be >= 0: 0 (a clock too coarse to see the solve) loads, -1 does not."""
    d = copy.deepcopy(solved)
    d["wall_time"] = 0.0
    assert _load(tmp_path, d).wall_time == 0.0
    d["wall_time"] = -1.0
    with pytest.raises(SolutionFileError, match="wall_time"):
        _load(tmp_path, d)
    # U15 (the lower bound made strict)


def test_max_abs_u_must_be_the_saved_torques_extremes(solved, tmp_path):
    """metrics.max_abs_u (per joint) is checked against the saved u: a hand-edited value is
    refused, naming the field."""
    d = copy.deepcopy(solved)
    d["metrics"]["max_abs_u"] = [v * 0.5 for v in d["metrics"]["max_abs_u"]]
    with pytest.raises(SolutionFileError, match="max_abs_u"):
        _load(tmp_path, d)
    # U16 (max_abs_u not compared with the samples)


# ------------------------------------------------------------- simulation.json
def _steps(*times):
    return [
        {"t": list(t), "q": [[0.0] * 5] * len(t), "stance": STANCES[0], "foot": [0.0, 0.0]}
        for t in times
    ]


def _simulation(tmp_path, samples, **extra):
    path = tmp_path / "simulation.json"
    path.write_text(json.dumps({"format": SIMULATION_FORMAT, "samples": samples,
                                "solution": "solution.json", **extra}))  # fmt: skip
    return path


def test_a_step_may_start_where_the_last_one_ended(tmp_path):
    """The steps' times go on: step 1 starting at the instant step 0 ended (the impact) is
    read; starting before it is refused."""
    data, _ = read_simulation(_simulation(tmp_path, _steps([0.0, 0.5], [0.5, 1.0])))
    assert len(data["samples"]) == 2
    with pytest.raises(SolutionFileError, match="before step 0 ends"):
        read_simulation(_simulation(tmp_path, _steps([0.0, 0.5], [0.4, 1.0])))
    # U17 (< made <=)


def test_a_simulation_of_a_solution_folder_notices_the_solution_changed(tmp_path):
    """A simulation recorded with the folder of its solution (as ``rabbit-pin simulate DIR``
    does) still checks the hash of that folder's solution.json: changed since, it is refused."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "solution.json").write_text("the simulated version")
    sim = write_simulation(tmp_path / "sim", "rabbit", [], _steps([0.0, 0.5]), {"solution": run})
    data, target = read_simulation(sim)
    sol = SimpleNamespace(robot_model=None, robot="rabbit")
    check_simulated_solution(data, target, sol, sim)  # unchanged: fine
    (run / "solution.json").write_text("a later version")
    with pytest.raises(SolutionFileError, match="changed since"):
        check_simulated_solution(data, target, sol, sim)
    # U18 (the hash checked on the folder's path, so never)


def test_a_simulation_finds_its_solution_after_both_are_moved_together(tmp_path):
    """The solution's path is stored relative to the simulation's folder: a tree holding both,
    moved elsewhere, still points at its own solution."""
    tree = tmp_path / "a"
    (tree / "run").mkdir(parents=True)
    (tree / "run" / "solution.json").write_text("{}")
    write_simulation(tree / "sim", "rabbit", [], _steps([0.0, 0.5]), {"solution": tree / "run"})
    moved = tmp_path / "b"
    shutil.move(tree, moved)
    data, target = read_simulation(moved / "sim")
    assert not Path(data["solution"]).is_absolute()
    assert target == (moved / "run").resolve()
    # U19 (the path stored absolute)


# ------------------------------------------------------------- staging folders
def test_a_reused_pid_with_another_start_token_is_not_alive():
    """process_alive(pid, token): this process with its own start token is alive; with another
    token it is a later process that reused the pid, so the owner is gone."""
    me, token = os.getpid(), start_token(os.getpid())
    if token == "x":
        pytest.skip("no start token on this system (/proc)")
    assert process_alive(me, token) and process_alive(me)
    assert not process_alive(me, token + "1")
    # U7 (any token alive)


def test_stale_staging_folders_are_told_by_their_owner_and_age(tmp_path):
    """A staging folder whose pid runs with another start token is stale (removed), its own
    process's is kept; an older version's (no owner in its name) is kept while young and
    removed once older than LEGACY_STAGE_AGE."""
    me, token = os.getpid(), start_token(os.getpid())
    if token == "x":
        pytest.skip("no start token on this system (/proc)")
    live = tmp_path / f"{STAGE_PREFIX}{me}-{token}-abc"
    reused = tmp_path / f"{STAGE_PREFIX}{me}-{token}1-abc"
    young, old = tmp_path / f"{STAGE_PREFIX}young", tmp_path / f"{STAGE_PREFIX}old"
    for p in (live, reused, young, old):
        p.mkdir()
    past = time.time() - 2 * LEGACY_STAGE_AGE
    os.utime(old, (past, past))
    assert sorted(remove_stale_stages(tmp_path)) == sorted([reused, old])
    assert live.is_dir() and young.is_dir()
    # U5 (the start token ignored), U6 (young legacy folders removed)
