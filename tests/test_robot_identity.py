"""Issue #29, the right robot: a solution, a simulation and a report are of the robot they were
made for. Its fingerprint (model/identity.py) is recorded in solution.json and simulation.json;
``simulate``, ``report``, ``view``, ``Simulator`` and ``write_report`` refuse another robot in one
line naming both, and the CLI loads the recorded URDF, not the built-in robot of the same name.

The solution used is the fast failing walk of the CLI (tests/helpers.FAST_FAILURE) given to a
RABBIT with a 30 kg torso whose URDF still says ``<robot name="rabbit">``.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from helpers import failed_walk
from test_outputs import cli, one_error_line, snapshot

import rabbit_pin as rp
from rabbit_pin.cli import EXIT_BAD_INPUT, EXIT_FAILED, main
from rabbit_pin.errors import RobotMismatchError, SolutionFileError
from rabbit_pin.model.identity import check_record, fingerprint, robot_record
from rabbit_pin.model.load import load_recorded
from rabbit_pin.model.spec import rabbit_urdf_path


def heavy_urdf(folder: Path, torso_mass: str = "30.0") -> Path:
    """RABBIT with another torso mass, its robot name still "rabbit"."""
    text = rabbit_urdf_path().read_text()
    assert text.count('<mass value="20.0"/>') == 1
    path = folder / "heavy.urdf"
    path.write_text(text.replace('<mass value="20.0"/>', f'<mass value="{torso_mass}"/>'))
    return path


@pytest.fixture(scope="module")
def walk(tmp_path_factory) -> Path:
    """The CLI's fast failing walk of RABBIT: a folder with its solution.json."""
    return failed_walk(tmp_path_factory.mktemp("walk") / "run")


@pytest.fixture
def heavy_run(tmp_path, walk, monkeypatch):
    """work/heavy/: a solution.json recorded for the heavy RABBIT (its URDF in work/)."""
    monkeypatch.chdir(tmp_path)
    heavy = rp.load_biped(str(heavy_urdf(tmp_path)))
    rp.Solution.load(walk).for_robot(heavy).save(tmp_path / "heavy")
    return tmp_path / "heavy", heavy


# ------------------------------------------------------------------ the fingerprint
def test_the_fingerprint_is_of_the_physics_not_the_file(tmp_path, robot):
    copy = tmp_path / "copy.urdf"
    shutil.copy(rabbit_urdf_path(), copy)
    same = rp.load_biped(str(copy))
    assert same.name == "copy" and same.urdf_path != robot.urdf_path
    assert same.fingerprint == robot.fingerprint == fingerprint(robot)
    heavy = rp.load_biped(str(heavy_urdf(tmp_path)))
    assert heavy.model.name == robot.model.name == "rabbit"
    assert heavy.fingerprint != robot.fingerprint
    # below print precision of a URDF still counts (12 digits), the rounding of parsing does not
    (tmp_path / "b").mkdir()
    slightly = rp.load_biped(str(heavy_urdf(tmp_path / "b", "20.000001")))
    assert slightly.fingerprint != robot.fingerprint


def test_a_joint_limit_is_part_of_the_fingerprint(tmp_path, robot):
    text = rabbit_urdf_path().read_text()
    assert 'effort="150"' in text or 'effort="150.0"' in text
    edited = text.replace('effort="150"', 'effort="120"', 1).replace(
        'effort="150.0"', 'effort="120.0"', 1
    )
    path = tmp_path / "weak.urdf"
    path.write_text(edited)
    assert rp.load_biped(str(path)).fingerprint != robot.fingerprint


def test_the_record_builds_the_same_robot_again(bolt, robot):
    for r in (robot, bolt):
        rec = check_record(json.loads(json.dumps(robot_record(r))), "x")
        again = load_recorded(rec)
        assert again.fingerprint == r.fingerprint
        assert again.lock == r.lock and again.knee_direction == r.knee_direction
        assert again.limit_defaults == r.limit_defaults


@pytest.mark.parametrize(
    "key, value, words",
    [
        ("fingerprint", "sha256:abc", ("fingerprint", "64 hex digits")),
        ("legs", {"left": ["a", "b"]}, ("legs",)),
        ("lock", {"j": "0"}, ("lock", "finite angle")),
        ("knee_direction", True, ("knee_direction",)),
        ("urdf", 3, ("urdf", "string")),
    ],
)
def test_a_damaged_robot_record_is_refused_naming_the_field(walk, tmp_path, key, value, words):
    d = json.loads((walk / "solution.json").read_text())
    d["robot_model"][key] = value
    (tmp_path / "solution.json").write_text(json.dumps(d))
    with pytest.raises(SolutionFileError, match="robot_model") as err:
        rp.Solution.load(tmp_path)
    for w in words:
        assert w in str(err.value)


# ------------------------------------------------------------------ the CLI records and checks
def test_a_step_run_records_its_robot(walk, robot):
    d = json.loads((walk / "solution.json").read_text())
    assert d["robot"] == "rabbit"
    assert d["robot_model"]["fingerprint"] == robot.fingerprint
    assert d["robot_model"]["urdf"] == str(robot.urdf_path.resolve())
    assert rp.Solution.load(walk).robot_model == d["robot_model"]


def test_simulate_loads_the_recorded_urdf_not_the_builtin_of_that_name(heavy_run, capsys):
    folder, heavy = heavy_run
    code = main(["simulate", str(folder), "--stairs", "1", "--no-poincare", "--quiet"])
    assert code in (0, EXIT_FAILED)
    err = capsys.readouterr().err
    assert "Traceback" not in err and "warning" not in err
    sim = json.loads((folder / "simulation.json").read_text())
    assert sim["robot_model"]["fingerprint"] == heavy.fingerprint  # not RABBIT's
    assert sim["robot"] == "rabbit"


def test_simulate_report_and_view_refuse_another_robot(heavy_run, capsys):
    folder, heavy = heavy_run
    before = snapshot(folder.parent)
    for argv in (
        ["simulate", str(folder), "--robot", "rabbit", "--stairs", "1"],
        ["view", str(folder), "--robot", "rabbit", "--html", "v.html"],
    ):
        assert main(argv) == EXIT_BAD_INPUT
        line = one_error_line(capsys.readouterr().err, "'heavy'", "'rabbit'", "heavy.urdf")
        assert "another robot's physics" in line
    assert snapshot(folder.parent) == before


def test_a_changed_or_missing_urdf_is_refused_in_one_line(heavy_run, capsys):
    folder, heavy = heavy_run
    urdf = Path(heavy.urdf_path)
    urdf.write_text(urdf.read_text().replace('<mass value="30.0"/>', '<mass value="31.0"/>'))
    before = snapshot(folder)
    assert main(["simulate", str(folder), "--stairs", "1"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "solution.json", "heavy.urdf", "now describes")
    urdf.unlink()
    assert main(["report", str(folder)]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "heavy.urdf", "cannot be loaded")
    assert snapshot(folder) == before  # no simulation.json, no report.html


def test_a_moved_builtin_solution_falls_back_to_the_builtin_robot(walk, tmp_path, capsys):
    """A solution of the built-in RABBIT whose recorded URDF path is gone (another machine)
    loads the built-in RABBIT when its fingerprint matches."""
    d = json.loads((walk / "solution.json").read_text())
    d["robot_model"]["urdf"] = str(tmp_path / "elsewhere" / "rabbit.urdf")
    (tmp_path / "moved").mkdir()
    (tmp_path / "moved" / "solution.json").write_text(json.dumps(d))
    sol = rp.Solution.load(tmp_path / "moved")
    robot, note = sol.load_robot()
    assert note is None and robot.urdf_path == rabbit_urdf_path()


def test_an_older_file_without_a_fingerprint_loads_with_a_warning_line(walk, tmp_path, capsys):
    d = json.loads((walk / "solution.json").read_text())
    del d["robot_model"]
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "solution.json").write_text(json.dumps(d))
    assert main(["view", str(tmp_path / "old"), "--html", str(tmp_path / "v.html")]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "warning:" in lines[0] and "no robot fingerprint" in lines[0]
    assert "Traceback" not in err
    assert (tmp_path / "v.html").stat().st_size > 10_000


@pytest.mark.slow
def test_report_of_an_older_file_warns_in_one_line(walk, tmp_path):
    d = json.loads((walk / "solution.json").read_text())
    del d["robot_model"]
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "solution.json").write_text(json.dumps(d))
    r = cli("report", "old", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("rabbit-pin report: warning:"), r.stderr
    assert (tmp_path / "old" / "report.html").exists()


# ------------------------------------------------------------------ the Python API
def test_simulator_and_write_report_refuse_another_robot(heavy_run, robot):
    folder, heavy = heavy_run
    sol = rp.Solution.load(folder)
    with pytest.raises(RobotMismatchError, match="'heavy'.*not for robot 'rabbit'"):
        rp.Simulator(robot, sol)
    rp.Simulator(heavy, sol)  # its own robot
    with pytest.raises(RobotMismatchError, match="another robot's physics"):
        rp.write_report(folder, robot=robot)
    assert not (folder / "report.html").exists()


def test_an_in_memory_solution_is_checked_by_name(walk, bolt, robot):
    sol = rp.Solution.load(walk)
    bare = type(sol)(**{**sol.__dict__, "robot_model": None, "source": None})
    assert bare.check_robot(robot) is None
    with pytest.raises(RobotMismatchError, match="'rabbit'.*'bolt'"):
        rp.Simulator(bolt, bare)


# ------------------------------------------------------------------ simulation.json
def _simulated(folder: Path) -> Path:
    code = main(["simulate", str(folder), "--stairs", "1", "--no-poincare", "--quiet"])
    assert code in (0, EXIT_FAILED)
    return folder / "simulation.json"


@pytest.fixture(scope="module")
def simulated(walk, tmp_path_factory) -> Path:
    """A copy of the walk's folder with its simulation.json."""
    run = tmp_path_factory.mktemp("sim") / "run"
    shutil.copytree(walk, run)
    _simulated(run)
    return run


def test_a_simulation_of_another_version_of_the_solution_is_refused(heavy_run, walk, capsys):
    folder, heavy = heavy_run
    sim = _simulated(folder)
    capsys.readouterr()
    # the folder's solution replaced by RABBIT's (through the package: its own file)
    rp.Solution.load(walk).save(folder)
    assert main(["view", str(folder), "--simulation", "--html", "r.html"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "simulation.json", "another version", "simulate again")
    # without the content hash, the robots are compared
    d = json.loads(sim.read_text())
    del d["solution_sha256"]
    sim.write_text(json.dumps(d))
    assert main(["view", str(folder), "--simulation", "--html", "r.html"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "simulated robot 'heavy'", "'rabbit'")
    assert not Path("r.html").exists()


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda s: s[0].update(foot=None), ("samples[0]", "foot")),
        (lambda s: s[0].update(q=[[0.0] * 4] * len(s[0]["t"])), ("samples[0].q", "shape")),
        (lambda s: s[0].update(t="abc"), ("samples[0].t",)),
        (lambda s: s[0].update(stance="middle"), ("stance", "'middle'")),
        (lambda s: s[0]["t"].reverse(), ("decreases",)),
        (lambda s: s[0].pop("q"), ("has no 'q'",)),
    ],
)
def test_view_refuses_a_damaged_simulation_in_one_line(simulated, work, capsys, edit, words):
    shutil.copytree(simulated, work / "run")
    sim = work / "run" / "simulation.json"
    d = json.loads(sim.read_text())
    edit(d["samples"])
    sim.write_text(json.dumps(d))
    assert main(["view", "run", "--simulation", "--html", "x.html"]) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "simulation.json", *words)
    assert not (work / "x.html").exists()


def test_a_damaged_simulation_in_the_real_cli(simulated, tmp_path):
    shutil.copytree(simulated, tmp_path / "run")
    sim = tmp_path / "run" / "simulation.json"
    d = json.loads(sim.read_text())
    d["samples"][0]["t"] = "abc"
    sim.write_text(json.dumps(d))
    r = cli("view", "run", "--simulation", "--html", "x.html", cwd=tmp_path)
    assert r.returncode == EXIT_BAD_INPUT
    one_error_line(r.stderr, "samples[0].t", "'abc'", "expected numbers")
    assert not (tmp_path / "x.html").exists()


def test_the_real_cli_refuses_another_robot_in_a_subprocess(heavy_run):
    folder, heavy = heavy_run
    r = cli("simulate", folder.name, "--robot", "rabbit", "--stairs", "1", cwd=folder.parent)
    assert r.returncode == EXIT_BAD_INPUT
    one_error_line(r.stderr, "'heavy'", "'rabbit'")
    assert not (folder / "simulation.json").exists()
