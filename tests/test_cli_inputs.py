"""Issue #14, silently wrong or a traceback: every input that makes no sense is refused in one
line (exit 1) before any work, and the inputs that were ignored are now honoured.

The CLI runs for real (``main([...])`` in a temporary directory); each case checks the exit
status, the one-line message, no traceback, and that nothing was written.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import FAST, failed_walk, refused

from rabbit_pin.cli import EXIT_FAILED, main
from rabbit_pin.cli.commands import _load_robot, _problem
from rabbit_pin.cli.parser import get_argument_parser
from rabbit_pin.errors import InvalidArgumentError, SolutionFileError
from rabbit_pin.model import load_rabbit
from rabbit_pin.postures import boundary_configurations
from rabbit_pin.solution import Solution
from rabbit_pin.stairs import Stairs


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """A folder with a (failed, fast) walk's solution.json."""
    return failed_walk(tmp_path_factory.mktemp("walk") / "run")


@pytest.mark.parametrize(
    "argv, words",
    [
        (["climb", "--seed", "-1", "--starts", "2"], ("--seed", ">= 0")),
        (["climb", "--starts", "0"], ("--starts", ">= 1")),
        (["sweep", "--workers", "0"], ("--workers", ">= 1")),
        (["climb", "--workers", "0"], ("--workers 0", ">= 1")),
        (["climb", "--periodic", "--no-periodic"], ("--no-periodic", "not allowed")),
        (["climb", "--exact", "--zero-dynamics", "collocation"], ("--exact", "not allowed")),
        (["climb", "--knee-bend", "-1"], ("knee_bend=-1.0", "expected 0 <= knee_bend")),
        (["climb", "--duration", "nan"], ("--duration", "finite")),
        (["climb", "--mu", "inf"], ("--mu", "finite")),
        (["climb", "--tread", "0"], ("tread=0.0",)),
        (["view", "x", "--port", "70000"], ("--port", "0 .. 65535")),
        (["view", "x", "--steps", "0"], ("--steps", ">= 1")),
        (["simulate", "x", "--stairs", "0"], ("--stairs", ">= 1")),
        (["simulate", "x", "--perturb", "nan"], ("--perturb", "finite")),
        (["simulate", "x", "--torque-limit", "0"], ("--torque-limit 0", "> 0")),
        (["simulate", "x", "--torque-limit", "-150"], ("--torque-limit -150", "> 0")),
        (["simulate", "x", "--torque-limit", "inf"], ("--torque-limit", "finite")),
        (["simulate", "x", "--torque-limit", "lots"], ("--torque-limit", "not a number")),
        (["simulate", "x", "--mu", "0"], ("--mu 0", "> 0")),
        (["simulate", "x", "--mu", "nan"], ("--mu", "finite")),
        (["climb", "--exact", "--push-margin", "-0.3"], ("push=-0.3", "push margin >= 0")),
        (["climb", "--push-margin", "0.3"], ("push=0.3", "exact zero dynamics")),
        (["climb", "--exact", "--push-margin", "inf"], ("--push-margin", "finite")),
        (["sweep", "--rise", "0.1:0.2:100000000"], ("--rise", "at most 10000 points")),
        (["sweep", "--rise", "0.1:0.2:200", "--duration", "0.4:0.6:200"], ("40000 points",)),
        (["climb", "--tread", "0.01"], ("cannot be stood on", "stance tibia", "inside")),
    ],
)
def test_nonsense_is_refused_in_one_line_before_any_work(work, capsys, argv, words):
    refused(capsys, [*argv, *(["-o", "out"] if argv[0] in ("climb", "sweep") else [])], *words)
    assert not (work / "out").exists() or not (work / "out" / "rows.jsonl").exists()
    if argv[0] != "sweep":
        assert not (work / "out").exists()  # a refused run creates nothing


def test_a_negative_knee_bend_is_refused_not_mirrored():
    robot = load_rabbit()
    bent = boundary_configurations(robot, Stairs(0.4, 0.2), knee_bend=0.2)
    assert bent != boundary_configurations(robot, Stairs(0.4, 0.2))
    with pytest.raises(InvalidArgumentError, match="knee_bend=-0.2"):
        boundary_configurations(robot, Stairs(0.4, 0.2), knee_bend=-0.2)


def test_a_spec_of_binary_bytes_is_one_line(work, capsys):
    (work / "bin.toml").write_bytes(bytes(range(256)) * 3)
    refused(capsys, ["climb", "--spec", "bin.toml", "-o", "out"], "bin.toml", "not a text file")


@pytest.mark.parametrize("command", ["view", "simulate"])
def test_a_solution_holding_a_json_list_is_one_line(work, capsys, command):
    (work / "d").mkdir()
    (work / "d" / "solution.json").write_text("[1, 2, 3]")
    argv = [command, "d", *(["--html", "r.html"] if command == "view" else ["--stairs", "1"])]
    refused(capsys, argv, "d/solution.json", "not a rabbit_pin solution")
    assert sorted(p.name for p in work.iterdir()) == ["d"]


def test_a_truncated_coefficient_array_is_refused(work, capsys, solved):
    d = json.loads((solved / "solution.json").read_text())
    d["coefficients"]["bernstein"] = [row[:-1] for row in d["coefficients"]["bernstein"]]
    (work / "t").mkdir()
    (work / "t" / "solution.json").write_text(json.dumps(d))
    with pytest.raises(SolutionFileError, match="'coefficients' has shape"):
        Solution.load(work / "t")
    refused(capsys, ["simulate", "t", "--stairs", "1"], "coefficients", "shape")
    refused(capsys, ["view", "t", "--html", "t.html"], "coefficients", "shape")


def test_a_simulation_without_samples_is_one_line(work, capsys, solved):
    sim = work / "sim"
    sim.mkdir()
    (sim / "solution.json").write_text((solved / "solution.json").read_text())
    (sim / "simulation.json").write_text(
        json.dumps({"format": "rabbit_pin.simulation/1", "robot": "rabbit", "solution": "x"})
    )
    refused(capsys, ["view", "sim", "--simulation", "--html", "s.html"], "'samples'")


def test_view_refuses_another_robot(work, capsys, solved):
    refused(
        capsys,
        ["view", str(solved), "--robot", "bolt", "--html", "b.html"],
        "solved for robot 'rabbit'",
        "'bolt'",
    )
    assert not (work / "b.html").exists()


def test_a_spec_limit_is_not_overridden_by_a_cli_default(work):
    from rabbit_pin.model.spec import builtin_spec

    bolt = builtin_spec("bolt")
    legs = "".join(
        f'[legs.{side}]\nhip = "{h}"\nknee = "{k}"\nfoot = "{f}"\n'
        for side, (h, k, f) in bolt.legs.items()
    )
    spec = work / "mu.toml"
    spec.write_text(
        f'urdf = "{bolt.urdf}"\nknee = "backward"\n{legs}'
        "[lock]\nFL_HAA = 0.0\nFR_HAA = 0.0\n[limits]\nmu = 0.3\nnormal_force = 0.3\n"
    )
    args = get_argument_parser().parse_args(["walk", "--robot", str(spec), "--tread", "0.1"])
    assert _problem(args, _load_robot(args)).limits.mu == 0.3  # the spec's, not 0.69
    args = get_argument_parser().parse_args(
        ["walk", "--robot", str(spec), "--tread", "0.1", "--mu", "0.5"]
    )
    assert _problem(args, _load_robot(args)).limits.mu == 0.5  # a flag given wins


def test_the_table_prints_the_friction_limit_given(work, capsys):
    assert main([*FAST, "--mu", "0.3", "-o", "out"]) == EXIT_FAILED
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("max friction"))
    assert line.rstrip().endswith("<= 0.3") and "0.69" not in line
    sol = Solution.load(work / "out")
    assert sol.problem.limits.mu == 0.3
    assert np.isfinite(sol.metrics["min_body_clearance"])


def test_the_cli_package_keeps_its_entry_points():
    """``from rabbit_pin.cli import main`` and the ``rabbit_pin.cli:run`` console script."""
    import rabbit_pin.cli as cli

    assert callable(cli.main) and callable(cli.run) and callable(cli.get_argument_parser)
    text = (Path(__file__).parent.parent / "pyproject.toml").read_text()
    assert 'rabbit-pin = "rabbit_pin.cli:run"' in text


def test_library_entry_points_refuse_nonsense(solved, tmp_path):
    """The functions behind the commands check their inputs and outputs first, too."""
    from rabbit_pin.errors import OutputError, ReportError
    from rabbit_pin.report import write_report
    from rabbit_pin.simulate import Simulator
    from rabbit_pin.viewer import write_replay_html

    sol = Solution.load(solved)
    robot = load_rabbit()
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(InvalidArgumentError, match="torque_limit"):
            Simulator(robot, sol, torque_limit=bad)
    sim = Simulator(robot, sol)
    with pytest.raises(InvalidArgumentError, match="stairs=0"):
        sim.run(0)
    with pytest.raises(InvalidArgumentError, match="dq_push"):
        sim.run(1, [np.nan, 0, 0, 0, 0])
    (tmp_path / "f").write_text("a file")
    with pytest.raises(ReportError, match="not a directory"):
        write_report(solved, tmp_path / "f" / "report.html")
    with pytest.raises(OutputError, match="is a directory"):
        write_replay_html(robot, sol.t, sol.q, path=tmp_path)


def test_simulate_parses_a_controller_torque_limit_and_the_ground_friction():
    parser = get_argument_parser()
    assert parser.parse_args(["simulate", "d"]).mu is None
    assert parser.parse_args(["simulate", "d", "--mu", "0.69"]).mu == 0.69
    assert parser.parse_args(["climb"]).push_margin == 0.0
    assert parser.parse_args(["climb", "--exact", "--push-margin", "0.3"]).push_margin == 0.3
    assert parser.parse_args(["simulate", "d"]).torque_limit is None
    assert parser.parse_args(["simulate", "d", "--torque-limit", "150"]).torque_limit == 150.0
    assert parser.parse_args(["simulate", "d", "--torque-limit", "2.5e1"]).torque_limit == 25.0


@pytest.mark.parametrize("engine", ["rigid", "mujoco"])
def test_the_controller_torque_limit_reaches_either_engine(work, capsys, solved, engine):
    """--torque-limit saturates the controller, not the plan: simulation.json records it and
    no torque of the run exceeds it."""
    if engine == "mujoco":
        pytest.importorskip("mujoco")
    argv = ["simulate", str(solved), "--stairs", "1", "--no-poincare", "--quiet"]
    main([*argv, "--engine", engine, "--torque-limit", "7", "--mu", "0.5", "-o", "sim"])
    out = capsys.readouterr().out
    assert "torque limit 7 N m, friction 0.5" in out
    data = json.loads((work / "sim" / "simulation.json").read_text())
    assert data["torque_limit"] == 7.0
    assert (data["mu"] if engine == "rigid" else data["contact"]["mu"]) == 0.5
    steps = data["steps"]
    assert steps and all(s["max_torque"] <= 7.0 + 1e-9 for s in steps), steps
