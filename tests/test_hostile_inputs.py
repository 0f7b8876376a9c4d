"""Issue #29, inputs: what makes no sense is refused early, in one line, with no traceback and
no hang; what can be refused before any work is refused before any work.

CLI cases of the issue run the real command (``python -m rabbit_pin.cli``) in a temporary
directory and check the exit status, the one-line message, no traceback, and the files before
and after; the further hostile cases found by trying every subcommand call ``main([...])``.
The Python API's wrong types are checked for every public name of ``rabbit_pin.__all__``.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import failed_walk, refused

import rabbit_pin as rp
from rabbit_pin.cli import EXIT_BAD_INPUT, main
from rabbit_pin.errors import InvalidArgumentError, RobotSpecError, SimulationError
from rabbit_pin.feasibility import check_feasible

REPO = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))


def files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def rabbit_pin_cli(folder: Path, *argv: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "rabbit_pin.cli", *argv],
        cwd=folder,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def refused_by_the_command(folder: Path, argv: list[str], *words: str) -> str:
    """The real command exits 1 with one 'error:' line naming ``words``, no traceback, no
    solve started, and the folder as it was."""
    before = files(folder)
    r = rabbit_pin_cli(folder, *argv)
    assert r.returncode == EXIT_BAD_INPUT, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and ": error: " in lines[0], r.stderr
    for w in words:
        assert w in lines[0], lines[0]
    assert "round " not in r.stdout and "start " not in r.stdout  # no solve started
    assert files(folder) == before
    return lines[0]


#: How a refusal test runs the command: in this process (the fast suite), or as the real
#: ``rabbit-pin`` in a subprocess (the slow suite runs both).
HOW = ["in-process", pytest.param("real", marks=pytest.mark.slow)]


def refused_either_way(how, folder: Path, argv: list[str], capsys, monkeypatch, *words) -> str:
    """:func:`refused_by_the_command` (``how`` = "real") or the same checks on ``main(argv)``
    run in ``folder``: exit 1, one 'error:' line naming ``words``, no solve started, the
    folder as it was."""
    if how == "real":
        return refused_by_the_command(folder, argv, *words)
    before = files(folder)
    monkeypatch.chdir(folder)
    line = refused(capsys, argv, *words)
    assert files(folder) == before
    return line


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """A folder with a (failed, fast) level walk's solution.json."""
    return failed_walk(tmp_path_factory.mktemp("walk") / "run")


@pytest.fixture(scope="module")
def simulated(solved, tmp_path_factory):
    """A folder with the walk's solution and a two-step simulation.json of it."""
    out = tmp_path_factory.mktemp("sim")
    (out / "solution.json").write_text((solved / "solution.json").read_text())
    main(["simulate", str(out), "--stairs", "2", "--no-poincare", "--quiet"])
    assert (out / "simulation.json").exists()
    return out


# ---------------------------------------------------------------------- sweep
@pytest.mark.parametrize(
    "argv, words",
    [
        (["--mu", "0"], ("sweep axis 'mu' has 0", "limits.mu=0.0", "positive")),
        (["--tread", "-1"], ("sweep axis 'tread' has -1", "positive width")),
        (["--duration", "0"], ("sweep axis 'duration' has 0", "T > 0")),
        (["--axes", "rise,rise"], ("--axes 'rise,rise'", "not the same one twice")),
        (["--rise", "0.2:0.2:3"], ("'rise' has [0.2] more than once",)),
        (["--duration", "0.01"], ("every point of the grid is refused", "mean speed")),
    ],
)
@pytest.mark.parametrize("how", HOW)
def test_sweep_refuses_what_climb_refuses(tmp_path, argv, words, how, capsys, monkeypatch):
    """sweep --mu 0, --tread -1, --duration 0 exited 0 with '0 of 1 feasible'; --axes
    rise,rise was accepted; a grid no point of which can be solved is refused too."""
    argv = ["sweep", *argv, "-o", "atlas", "--quiet"]
    refused_either_way(how, tmp_path, argv, capsys, monkeypatch, *words)


@pytest.mark.parametrize(
    "axes, words",
    [
        ({"rise": [float("nan")]}, "sweep axis 'rise' has nan"),
        ({"rise": "0.1"}, "expected a list of numbers"),
        ({"rise": 0.1}, "expected a list of numbers"),
        ({"rise": [True]}, "has True"),
        ({"rise": []}, "no values"),
        ({"mu": [0.5, -0.1]}, "'mu' has -0.1"),
    ],
)
def test_a_sweep_spec_refuses_axes_that_are_not_lists_of_numbers(axes, words):
    with pytest.raises(InvalidArgumentError, match=words.replace("[", r"\[")):
        rp.SweepSpec(axes=axes)


def test_a_sweep_spec_normalizes_its_axes_and_refuses_wrong_settings():
    spec = rp.SweepSpec(axes={"rise": np.array([0.1, 0.2]), "duration": (0.5,)})
    assert spec.axes == {"rise": [0.1, 0.2], "duration": [0.5]}
    assert json.loads(json.dumps(spec.axes)) == spec.axes  # written to sweep.json as is
    with pytest.raises(TypeError, match="axes="):
        rp.SweepSpec(axes=[("rise", [0.1])])
    with pytest.raises(TypeError, match="robot=3"):
        rp.SweepSpec(robot=3)
    with pytest.raises(InvalidArgumentError, match="solver='ipopt'"):
        rp.SweepSpec(solver="ipopt")
    for bad in (True, "10", float("inf"), 0.0):
        with pytest.raises(InvalidArgumentError, match="timeout="):
            rp.SweepSpec(timeout=bad)
    with pytest.raises(InvalidArgumentError, match="dense grid of 80001 points"):
        rp.SweepSpec(dense_factor=2000)


def test_a_sweep_records_its_impossible_points_without_solving_them(robot):
    """check_points: the points no motion can satisfy and why (the mean speed here), before
    any solve; the possible point is not among them."""
    from rabbit_pin.sweep import check_points

    spec = rp.SweepSpec(axes={"duration": [0.05, 0.5]})
    refused_points = check_points(spec)
    assert list(refused_points) == [(0.2, 0.4, 0.05, 0.69)]
    assert "mean speed" in refused_points[(0.2, 0.4, 0.05, 0.69)]


def test_run_sweep_checks_its_arguments_before_creating_anything(tmp_path):
    with pytest.raises(TypeError, match="spec='notaspec'"):
        rp.run_sweep("notaspec", tmp_path / "s")
    with pytest.raises(TypeError, match="output=42"):
        rp.run_sweep(rp.SweepSpec(), 42)
    with pytest.raises(TypeError, match="progress=42"):
        rp.run_sweep(rp.SweepSpec(), tmp_path / "s", progress=42)
    with pytest.raises(TypeError, match="executor="):
        rp.run_sweep(rp.SweepSpec(), tmp_path / "s", executor="local")
    with pytest.raises(InvalidArgumentError, match="workers=100000; expected at most"):
        rp.run_sweep(rp.SweepSpec(), tmp_path / "s", workers=100_000)
    with pytest.raises(InvalidArgumentError, match="every point of the grid is refused"):
        rp.run_sweep(rp.SweepSpec(axes={"tread": [0.01]}), tmp_path / "s")
    assert not (tmp_path / "s").exists()


# ---------------------------------------------------------------------- flags that did nothing
def test_view_steps_with_a_simulation_replays_its_first_steps(robot, simulated, tmp_path):
    """view DIR --simulation --steps N ignored N: now the first N simulated steps, and more
    than the simulation holds is refused."""
    from rabbit_pin.simulate import read_simulation
    from rabbit_pin.viewer import simulation_frames

    data, _ = read_simulation(simulated)
    samples = data["samples"]
    held = len(samples)
    first = len(samples[0]["t"])
    times, frames = simulation_frames(robot, samples, 1)
    assert len(times) == len(frames) == first
    assert len(simulation_frames(robot, samples)[0]) == sum(len(s["t"]) for s in samples)
    argv = ["view", str(simulated), "--simulation", "--steps", str(held + 1), "--html", "r.html"]
    refused_by_the_command(tmp_path, argv, f"holds {held} steps")


def test_info_refuses_urdf_and_robot_together(tmp_path):
    """info --urdf F --robot bolt printed bolt, ignoring --urdf."""
    urdf = str(REPO / "models" / "rabbit.urdf")
    refused_by_the_command(
        tmp_path, ["info", "--urdf", urdf, "--robot", "bolt"], "--robot", "not allowed"
    )


@pytest.mark.parametrize("name", ["torque", "speed", "mu", "normal_force", "tau_v", "clearance"])
def test_a_bool_is_not_a_number(name):
    """rp.Limits(torque=True) was a 1 N m limit."""
    with pytest.raises(InvalidArgumentError, match=f"limits.{name}=True is not a number"):
        rp.Limits(**{name: True})
    with pytest.raises(InvalidArgumentError, match="duration=True"):
        rp.ClimbProblem(duration=True)
    with pytest.raises(InvalidArgumentError, match="dense_factor=True"):
        rp.ClimbProblem(dense_factor=True)
    with pytest.raises(InvalidArgumentError, match="tread=True"):
        rp.Stairs(tread=True)


# ---------------------------------------------------------------------- refused before any work
@pytest.mark.parametrize(
    "argv, words",
    [
        (["--torso-lean", "10"], ("q_start (lift-off)", "left_hip at -11.05", "[-2.6, 2.6]")),
        (["--duration", "0.01"], ("q2 moves 1.3140 rad", "131.4 rad/s", "limits.speed = 10")),
        (["--clearance", "1.2"], ("limits.clearance=1.2 m", "1.133 m from these stairs")),
        (["--normal-force", "5000"], ("limits.normal_force=5000 N", "at most 1162 N")),
        (["--dense-factor", "2000"], ("80001 points", "at most 10001")),
    ],
)
@pytest.mark.parametrize("how", HOW)
def test_impossible_climbs_are_refused_before_any_solve(tmp_path, argv, words, how, capsys,
                                                        monkeypatch):  # fmt: skip
    """--torso-lean 10, --duration 0.01 and a clearance or a normal force no step can reach
    were solved for minutes; --dense-factor 2000 took 0.8 GB a worker."""
    refused_either_way(how, tmp_path, ["climb", *argv, "-o", "out"], capsys, monkeypatch, *words)


def test_solve_refuses_an_impossible_problem_before_building_it(robot, monkeypatch):
    """rp.solve runs check_feasible first: the formulation is never built."""
    import rabbit_pin.solver.driver as driver

    def no_formulation(*_):
        raise AssertionError("the formulation was built")

    monkeypatch.setattr(driver, "formulation_for", no_formulation)
    for problem, words in (
        (rp.ClimbProblem(duration=0.1), "mean speed"),
        (rp.ClimbProblem(limits=rp.Limits(knee=(0.0, 1.0))), "limits.knee"),
        (rp.ClimbProblem(limits=rp.Limits(clearance=2.0)), "beyond the legs' reach"),
    ):
        with pytest.raises(InvalidArgumentError, match=words):
            rp.solve(problem, robot)


def test_the_necessary_conditions_pass_every_problem_the_package_solves(robot, bolt):
    """check_feasible refuses none of the README's problems (the paper's climb, descent, level
    walk, the periodic, exact and robust climbs) nor Bolt's."""
    for kw in (
        {},
        {"rise": -0.2},
        {"rise": 0.0},
        {"hip_back": 0.4, "degree": 6, "periodic": True},
        {"hip_back": 0.4, "degree": 6, "zero_dynamics": "exact"},
        {
            "hip_back": 0.4,
            "torso_lean": 0.1,
            "degree": 8,
            "duration": 0.55,
            "zero_dynamics": "exact",
            "limits": rp.Limits(mu=0.55, normal_force=30.0),
        },
    ):
        check_feasible(rp.stair_problem(robot, **kw), robot)
    check_feasible(rp.ClimbProblem(), robot)
    check_feasible(rp.stair_problem(bolt, rise=0.05, tread=0.1, limits=rp.limits_for(bolt)), bolt)


def test_the_mean_speed_bound_is_the_step_itself(robot):
    """At exactly |q_end - q_start| / T = speed the step is possible (a straight line in q at
    that speed); a little less speed and it is refused."""
    p = rp.ClimbProblem()
    fastest = float(np.abs(np.subtract(p.q_end, p.q_start)).max()) / p.duration
    check_feasible(p.with_(limits=rp.Limits(speed=fastest)), robot)
    with pytest.raises(InvalidArgumentError, match="mean speed"):
        check_feasible(p.with_(limits=rp.Limits(speed=0.999 * fastest)), robot)


def test_the_clearance_bound_is_reached_by_a_posture(robot):
    """The bound is an upper bound within 1e-3 of the reach: a posture with the swing knee at
    that reach, the stance leg straight and the swing femur pointing up and back, puts the
    swing tibia within 2e-3 m of it (so the bound refuses nothing a posture allows)."""
    from rabbit_pin.feasibility import _tibia_reach

    p = rp.ClimbProblem()
    reach, bound = _tibia_reach(p, robot)
    assert reach == pytest.approx(1.2)
    lean = np.linspace(-1.2, 0.0, 121)[:, None]  # the stance leg straight, tilted back
    a = np.linspace(-np.pi, np.pi, 721)[None, :]  # the swing femur's direction
    knee = np.stack(
        (0.8 * np.sin(lean) + 0.4 * np.sin(a), 0.8 * np.cos(lean) + 0.4 * np.cos(a)), axis=-1
    )
    best = float(p.stairs.distance(knee).max())
    assert best <= bound <= best + 2e-3


def test_a_posture_outside_limits_knee_is_named(robot):
    p = rp.ClimbProblem(limits=rp.Limits(knee=(0.0, 1.0)))
    with pytest.raises(InvalidArgumentError, match=r"q2 at 1.3140 rad, outside limits.knee"):
        check_feasible(p, robot)


# ---------------------------------------------------------------------- tracebacks
def _zero_tibia(folder: Path) -> Path:
    text = (REPO / "models" / "rabbit.urdf").read_text()
    i = text.index('<joint name="left_foot_joint"')
    path = folder / "zero_tibia.urdf"
    path.write_text(text[:i] + text[i:].replace('xyz="0 0 -0.4"', 'xyz="0 0 0"', 1))
    return path


@pytest.mark.slow
def test_a_zero_length_tibia_is_refused_when_the_urdf_is_read(tmp_path):
    """info accepted it; climb ended in ZeroDivisionError."""
    urdf = _zero_tibia(tmp_path)
    words = ("zero_tibia.urdf", "the left tibia is 0 m long", "'left_knee' to foot frame")
    refused_by_the_command(tmp_path, ["info", "--urdf", urdf.name], *words)
    refused_by_the_command(tmp_path, ["climb", "--robot", urdf.name, "-o", "out"], *words)


def test_a_spec_knee_range_that_is_not_a_pair_is_one_line(tmp_path):
    """[limits] knee = [0, 1, 2] and rp.Limits(knee=(0.0,)) were tracebacks."""
    (tmp_path / "k.toml").write_text(
        f'urdf = "{REPO / "models" / "rabbit.urdf"}"\n[limits]\nknee = [0, 1, 2]\n'
    )
    refused_by_the_command(
        tmp_path, ["climb", "--robot", "k.toml", "-o", "out"], "k.toml", "[limits] knee"
    )
    for knee in ((0.0,), (0, 1, 2), 5, "0,1", (0.0, float("nan"))):
        with pytest.raises(InvalidArgumentError, match="limits.knee"):
            rp.Limits(knee=knee)
    assert rp.Limits(knee=[0, 2]).knee == (0.0, 2.0)
    with pytest.raises(RobotSpecError, match=r"\[limits\] mu = 'x'"):
        rp.load_biped("rabbit", spec={"limits": {"mu": "x"}})
    with pytest.raises(RobotSpecError, match=r"\[lock\] = 5"):
        rp.load_biped("rabbit", spec={"lock": 5})


def _children(pid: int) -> list[str]:
    try:
        return Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    except OSError:
        return []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_during_a_multi_start_is_one_line(tmp_path):
    """Ctrl-C (SIGINT to the terminal's whole process group) once the multi-start's workers
    exist and the parent prints its rounds' progress: every idle worker printed a
    KeyboardInterrupt traceback of its own. Synchronized on the first progress line (the
    starts, limited to 5 iterations, all fail, and the rounds run in the parent beside the
    idle pool)."""
    argv = ["climb", "--maxiter", "5", "--starts", "2", "--workers", "2", "--no-figures"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "rabbit_pin.cli", *argv, "-o", "out"],
        cwd=tmp_path,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        seen = []
        for line in proc.stdout:
            seen.append(line)
            if line.lstrip().startswith("round"):
                break
        assert any(ln.lstrip().startswith("round") for ln in seen), seen
        assert len(_children(proc.pid)) == 2  # the multi-start's pool, idle
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert proc.returncode == 130, err
    assert lines == ["rabbit-pin climb: interrupted"], err
    assert not (tmp_path / "out").exists()  # the solve writes nothing


def test_stop_workers_ends_running_jobs_without_waiting(tmp_path):
    """An interrupted parent ends its workers: a job that would run for minutes is gone."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    from rabbit_pin.processes import die_with_parent, stop_workers

    ex = ProcessPoolExecutor(1, mp_context=get_context("fork"), initializer=die_with_parent)
    fut = ex.submit(time.sleep, 600)  # a job nobody will wait for
    while not fut.running():
        time.sleep(0.01)
    procs = list(ex._processes.values())
    stopping = threading.Thread(target=stop_workers, args=(ex,), daemon=True)
    stopping.start()
    stopping.join(timeout=60)
    assert not stopping.is_alive()  # it did not wait for the 600 s job
    for p in procs:
        p.join(timeout=30)
        assert not p.is_alive()


def test_workers_ignore_ctrl_c():
    """die_with_parent: SIGINT is ignored in a worker (its parent ends it)."""
    code = (
        "import signal; from rabbit_pin.processes import die_with_parent; die_with_parent();"
        "print(signal.getsignal(signal.SIGINT) == signal.SIG_IGN)"
    )
    r = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True, text=True)
    assert r.stdout.strip() == "True", r.stderr


def test_atlas_smoothness_runs(robot, tmp_path):
    """benchmarks/atlas_smoothness.py failed on an ImportError (dense_check moved): it runs on
    a sweep folder of two points of one chain, the longer one 2x as costly."""
    from rabbit_pin.formulations import formulation_for

    rows = []
    for duration, cost in ((0.5, 100.0), (0.6, 200.0)):
        p = rp.stair_problem(robot, duration=duration)
        form = formulation_for(robot, p)
        coefficients = form.coefficients(form.straight_line())
        row = {"rise": 0.2, "tread": 0.4, "duration": duration, "mu": 0.69, "success": True}
        rows.append({**row, "cost": cost, "coefficients": np.asarray(coefficients).tolist()})
    (tmp_path / "atlas").mkdir()
    (tmp_path / "atlas" / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    r = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "atlas_smoothness.py"), "atlas"],
        cwd=tmp_path,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[1].split()[:6] == ["0.200", "0.60", "200.0", "0.50", "100.0", "2.00"], r.stdout
    assert "1 points above 1.3x" in r.stdout


@pytest.mark.slow
def test_mujoco_still_works_from_any_folder(tmp_path):
    """tools/mujoco_still.py wrote its default --png relative to the current folder (a
    FileNotFoundError from anywhere but the repository root): it is this checkout's docs/."""
    pytest.importorskip("mujoco")
    code = (
        "import runpy, sys; sys.argv = ['x']; "
        f"m = runpy.run_path({str(REPO / 'tools' / 'mujoco_still.py')!r}); "
        "print(m['get_parser']().parse_args(['d']).png)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=ENV, capture_output=True, text=True
    )
    assert r.returncode == 0, r.stderr
    assert Path(r.stdout.strip()) == REPO / "docs" / "robust-mujoco.png"
    r = subprocess.run(
        [sys.executable, str(REPO / "tools" / "mujoco_still.py"), "nowhere", "--png", "a.png"],
        cwd=tmp_path,
        env=ENV,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "nowhere" in r.stderr.splitlines()[-1] and not (tmp_path / "a.png").exists()


# ---------------------------------------------------------------------- the Python API's types
API = [
    # the robot
    ("load_biped", lambda R, P, S: rp.load_biped(None), TypeError, "source=None"),
    ("load_biped", lambda R, P, S: rp.load_biped("rabbit", legs=1), RobotSpecError, "legs = 1"),
    ("load_biped", lambda R, P, S: rp.load_biped("rabbit", lock=1), RobotSpecError, "lock = 1"),
    ("load_biped", lambda R, P, S: rp.load_biped("rabbit", spec=1), TypeError, "spec=1"),
    ("load_biped", lambda R, P, S: rp.load_biped(""), RobotSpecError, "empty robot name"),
    ("load_rabbit", lambda R, P, S: rp.load_rabbit(42), TypeError, "urdf_path=42"),
    ("Biped", lambda R, P, S: rp.Biped(None), TypeError, "urdf_path=None"),
    # the problem
    ("Stairs", lambda R, P, S: rp.Stairs(tread="a"), InvalidArgumentError, "tread='a'"),
    ("Stairs", lambda R, P, S: rp.Stairs(rise=None), InvalidArgumentError, "rise=None"),
    ("Limits", lambda R, P, S: rp.Limits(torque="1"), InvalidArgumentError, "torque='1'"),
    ("Limits", lambda R, P, S: rp.Limits(knee=(0.0,)), InvalidArgumentError, "limits.knee"),
    ("limits_for", lambda R, P, S: rp.limits_for("rabbit"), TypeError, "robot='rabbit'"),
    ("limits_for", lambda R, P, S: rp.limits_for(R, bogus=1), TypeError, r"\['bogus'\]"),
    ("ClimbProblem", lambda R, P, S: rp.ClimbProblem(stairs=1), TypeError, "stairs=1"),
    ("ClimbProblem", lambda R, P, S: rp.ClimbProblem(limits={}), TypeError, "limits={}"),
    (
        "ClimbProblem",
        lambda R, P, S: rp.ClimbProblem(q_start="abcde"),
        InvalidArgumentError,
        "q_start='abcde'",
    ),
    (
        "ClimbProblem",
        lambda R, P, S: rp.ClimbProblem(periodic="no"),
        InvalidArgumentError,
        "periodic='no'",
    ),
    (
        "stair_problem",
        lambda R, P, S: rp.stair_problem(R, rise="0.2"),
        InvalidArgumentError,
        "rise='0.2'",
    ),
    (
        "stair_problem",
        lambda R, P, S: rp.stair_problem(R, tread=None),
        InvalidArgumentError,
        "tread=None",
    ),
    ("stair_problem", lambda R, P, S: rp.stair_problem(R, bogus=1), TypeError, r"\['bogus'\]"),
    ("stair_problem", lambda R, P, S: rp.stair_problem("rabbit"), TypeError, "robot='rabbit'"),
    (
        "stair_problem",
        lambda R, P, S: rp.stair_problem(R, periodic="yes"),
        InvalidArgumentError,
        "periodic='yes'",
    ),
    # solving
    ("solve", lambda R, P, S: rp.solve("climb"), TypeError, "problem='climb'"),
    ("solve", lambda R, P, S: rp.solve(P, "rabbit"), TypeError, "robot='rabbit'"),
    ("solve", lambda R, P, S: rp.solve(P, R, progress=42), TypeError, "progress=42"),
    ("solve", lambda R, P, S: rp.solve(P, R, initial="x"), InvalidArgumentError, "initial='x'"),
    ("solve", lambda R, P, S: rp.solve(P, R, fallback=1), InvalidArgumentError, "fallback=1"),
    ("solve", lambda R, P, S: rp.solve(P, R, starts=10**9), InvalidArgumentError, r"1 \.\. 1000"),
    # using a gait
    ("Simulator", lambda R, P, S: rp.Simulator(R, None), TypeError, "sol=None"),
    ("Simulator", lambda R, P, S: rp.Simulator(None, S), TypeError, "robot=None"),
    (
        "Simulator",
        lambda R, P, S: rp.Simulator(R, S, omega="20"),
        InvalidArgumentError,
        "omega='20'",
    ),
    (
        "Simulator",
        lambda R, P, S: rp.Simulator(R, S, omega=1e6),
        InvalidArgumentError,
        "at most 1000 rad/s",
    ),
    ("Simulator", lambda R, P, S: rp.Simulator(R, S, mu="x"), InvalidArgumentError, "mu='x'"),
    (
        "Simulator",
        lambda R, P, S: rp.Simulator(R, S).run(10**6),
        InvalidArgumentError,
        "at most|1 .. 1000",
    ),
    (
        "Simulator",
        lambda R, P, S: rp.Simulator(R, S).run(1, "x"),
        InvalidArgumentError,
        "dq_push='x'",
    ),
    (
        "Simulator",
        lambda R, P, S: rp.Simulator(R, S).run(1, [1e3, 0, 0, 0, 0]),
        InvalidArgumentError,
        "at most 100 rad/s",
    ),
    ("Viewer", lambda R, P, S: rp.Viewer("rabbit"), TypeError, "robot='rabbit'"),
    ("Viewer", lambda R, P, S: rp.Viewer(R, timeout="x"), InvalidArgumentError, "timeout='x'"),
    (
        "write_replay_html",
        lambda R, P, S: rp.write_replay_html(None, S.t, S.q),
        TypeError,
        "robot=None",
    ),
    (
        "write_replay_html",
        lambda R, P, S: rp.write_replay_html(R, "t", "q"),
        InvalidArgumentError,
        "q='q'",
    ),
    (
        "write_replay_html",
        lambda R, P, S: rp.write_replay_html(R, S.t, S.q, steps=1000),
        InvalidArgumentError,
        "at most 100",
    ),
    ("write_report", lambda R, P, S: rp.write_report(42), TypeError, "directory=42"),
    ("write_report", lambda R, P, S: rp.write_report(".", html=3), TypeError, "html=3"),
    (
        "write_report",
        lambda R, P, S: rp.write_report(".", robot="rabbit"),
        TypeError,
        "robot='rabbit'",
    ),
    (
        "SweepSpec",
        lambda R, P, S: rp.SweepSpec(axes={"rise": "0.1"}),
        InvalidArgumentError,
        "list of numbers",
    ),
    ("run_sweep", lambda R, P, S: rp.run_sweep("notaspec", "x"), TypeError, "spec='notaspec'"),
    ("Planner", lambda R, P, S: rp.Planner("rabbit"), TypeError, "robot='rabbit'"),
    ("Planner", lambda R, P, S: rp.Planner(R, rise="0.2"), InvalidArgumentError, "rise"),
]

#: Public names that take no arguments a user could get wrong: the errors (a message), the
#: results the package returns (never built by a user) and the URDF path of RABBIT.
NOT_CALLED_WITH_USER_ARGUMENTS = {
    "ForwardDynamics": "returned by Biped.forward_dynamics",
    "Impact": "returned by Biped.impact",
    "InverseDynamics": "returned by Biped.inverse_dynamics",
    "Leg": "read off the URDF by the model builder",
    "PointKinematics": "returned by Biped.point_kinematics",
    "rabbit_urdf_path": "takes no argument",
    "Solution": "returned by solve; Solution.load's arguments are the outputs part's (H1)",
}


def test_every_public_name_is_audited():
    """A new public function without its argument check fails here: each name of __all__ is
    an exception class, in NOT_CALLED_WITH_USER_ARGUMENTS, or has a case in API."""
    audited = {name for name, *_ in API}
    for name in rp.__all__:
        obj = getattr(rp, name)
        if isinstance(obj, type) and issubclass(obj, Exception):
            continue
        assert name in audited or name in NOT_CALLED_WITH_USER_ARGUMENTS, name


@pytest.mark.parametrize(
    "name, call, error, words", API, ids=[f"{a[0]}-{i}" for i, a in enumerate(API)]
)
def test_the_api_answers_wrong_types_with_its_own_errors(
    robot, solved, name, call, error, words, monkeypatch
):
    """Each public function checks its arguments: the project's error or a TypeError naming
    the argument and what was expected (not numpy's internals or an AttributeError), before
    any work (a formulation is never built)."""
    import rabbit_pin.solver.driver as driver

    monkeypatch.setattr(driver, "formulation_for", lambda *_: pytest.fail("solved"))
    with pytest.raises(error, match=words) as info:
        call(robot, rp.ClimbProblem(), rp.Solution.load(solved))
    assert type(info.value) is error or isinstance(info.value, rp.RabbitPinError)


# ---------------------------------------------------------------------- hangs and sizes
def test_simulate_omega_1e6_is_refused(tmp_path):
    """simulate DIR --omega 1e6 ran 10 minutes at full CPU for 2 stairs."""
    refused_by_the_command(tmp_path, ["simulate", "d", "--omega", "1e6"], "--omega 1e6", "1000")


def test_a_step_over_the_integrators_budget_stops_in_one_line(
    robot, solved, monkeypatch, work, capsys
):
    """A closed loop too stiff for the budget: SimulationError in the API, one line from the
    command (and a state that overflows stops it as well)."""
    import rabbit_pin.simulate.rigid as rigid

    sol = rp.Solution.load(solved)
    monkeypatch.setattr(rigid, "MAX_EVALUATIONS", 50)
    with pytest.raises(SimulationError, match="more than 50 evaluations"):
        rp.Simulator(robot, sol).run(1)
    argv = ["simulate", str(solved), "--stairs", "1", "--quiet", "-o", "s"]
    refused(capsys, argv, "step 0", "more than 50")
    monkeypatch.setattr(rigid, "MAX_EVALUATIONS", 10**9)
    sim = rp.Simulator(robot, sol)
    monkeypatch.setattr(sim, "rhs", lambda t, x, stance: np.full(10, np.inf))
    with pytest.raises(SimulationError, match="overflowed"), np.errstate(all="ignore"):
        sim.step(np.array(sol.q[0]), np.array(sol.dq[0]), sol.problem.stance)


def test_view_html_steps_is_capped(tmp_path, solved):
    """view --html --steps 1000 wrote 40 MB."""
    refused_by_the_command(
        tmp_path, ["view", str(solved), "--html", "r.html", "--steps", "1000"], "at most 100"
    )


# ---------------------------------------------------------------------- every subcommand, attacked
@pytest.mark.parametrize(
    "argv, words",
    [
        (["climb", "--rise", "0.1", "--rise", "0.3"], ("--rise given twice", "0.1", "0.3")),
        (["info", "--robot", "rabbit", "--robot", "bolt"], ("--robot given twice",)),
        (["climb", "-o", ""], ("--output/-o ''", "empty string")),
        (["climb", "--robot", ""], ("--robot ''", "empty string")),
        (["sweep", "--scheduler", " "], ("--scheduler ' '", "empty string")),
        (["view", "", "--html", "r.html"], ("DIR ''",)),
        (["climb", "--rise", "-1e-3"], ("climb --rise -0.001", "rise > 0", "descend")),
        (["descend", "--rise", "0.2"], ("descend --rise 0.2", "rise < 0")),
        (["walk", "--rise", "0.1"], ("walk --rise 0.1", "level ground")),
        (["climb", "--rise", "-inf"], ("--rise '-inf'", "finite")),
        (["climb", "--robot", "/"], ("is a directory", "URDF file")),
        (["climb", "--tread", "1e-300"], ("tread=1e-300", "at least 0.001")),
        (["climb", "--duration", "1e300"], ("duration=1e+300", "at most 100 s")),
        (["climb", "--torque", "1e-300"], ("limits.torque=1e-300", "at least 1e-06")),
        (["climb", "--mu", "1e-300"], ("limits.mu=1e-300", "at least 1e-06")),
        (["climb", "--clearance-ramp", "1e-300"], ("clearance_ramp=1e-300", "at least 0.001")),
        (["climb", "--clearance", "1e9"], ("beyond the legs' reach",)),
        (["climb", "--normal-force", "1e9"], ("cannot hold",)),
        (["climb", "--speed", "1e-300"], ("limits.speed=1e-300", "at least 1e-06")),
        (["climb", "--rise", "1e300"], ("rise 1e+300 m are out of reach", "-1e+300 m")),
        (["climb", "--degree", "31"], ("degree=31", "2 .. 30")),
        (["climb", "--samples", "1000000"], ("samples=1000000", "3 .. 2001")),
        (["climb", "--starts", "1000000000"], ("starts=1000000000", "1 .. 1000")),
        (["climb", "--workers", "1000000000"], ("workers=1000000000", "per core")),
        (["climb", "--no-sqp-first"], ("sqp_first=False",)),
        (["sweep", "--workers", "1000000000"], ("workers=1000000000", "per core")),
        (["sweep", "--timeout", "0"], ("timeout=0.0",)),
        (["sweep", "--axes", ""], ("--axes ''",)),
        (["sweep", "--mu", "1e-300"], ("'mu' has 1e-300",)),
        (["simulate", "d", "--perturb", "1e300"], ("--perturb 1e300", "at most 100")),
        (["simulate", "d", "--stairs", "100000"], ("--stairs 100000", "at most 1000")),
        (["view", "d", "--steps", "101"], ("--steps 101", "at most 100")),
        (["report", "d", "--html", ""], ("--html ''",)),
    ],
)
def test_hostile_arguments_are_refused_in_one_line_before_any_work(work, capsys, argv, words):
    out = ["-o", "out"] if argv[0] in ("climb", "sweep") and "-o" not in argv else []
    refused(capsys, [*argv, *out], *words)
    assert not (work / "out").exists()


def test_a_refused_solve_leaves_no_run_directory(work, capsys):
    """The solve's own refusal (sqp_first without one start) comes before the run directory
    is created: the solve runs before it, and writes nothing."""
    refused(capsys, ["climb", "--no-sqp-first", "--starts", "2", "-o", "out"], "sqp_first=False")
    assert not (work / "out").exists()


def test_the_hostile_numbers_read_as_values_not_options():
    from rabbit_pin.cli.parser import get_argument_parser

    parser = get_argument_parser()
    assert parser.parse_args(["descend", "--rise", "-1e-3"]).rise == -0.001
    assert parser.parse_args(["descend", "--rise", "-.2"]).rise == -0.2
    assert math.isclose(parser.parse_args(["simulate", "d", "--perturb", "-1E1"]).perturb, -10)
