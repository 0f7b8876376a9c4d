"""Issue #29, silently wrong files: every field of a hand-edited solution.json is checked on
load (rabbit_pin/solution.py, check_solution_dict) and refused with a SolutionFileError naming
the file, the field, the value and what was expected; the CLI prints it as one line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import failed_walk
from test_outputs import cli, one_error_line

import rabbit_pin as rp
from rabbit_pin.cli import EXIT_BAD_INPUT, main
from rabbit_pin.errors import SolutionFileError


@pytest.fixture(scope="module")
def walk(tmp_path_factory) -> Path:
    return failed_walk(tmp_path_factory.mktemp("walk") / "run")


@pytest.fixture
def original(walk) -> dict:
    return json.loads((walk / "solution.json").read_text())


def _set(path: str, value):
    """An edit setting ``d[a][b]... = value`` for path "a.b..."."""

    def edit(d):
        *head, last = path.split(".")
        for k in head:
            d = d[k]
        d[last] = value

    return edit


def _t_scaled(d):
    d["t"] = (np.array(d["t"]) * 100.0).tolist()  # the step now lasts 50 s


def _t_reversed_middle(d):
    d["t"][1], d["t"][2] = d["t"][2], d["t"][1]


EDITS = [
    (_set("success", "false"), ("'success'", "'false'", "true or false")),
    (_set("success", 1), ("'success'", "true or false")),
    (_set("status", "0"), ("'status'", "an integer")),
    (_set("iterations", -1), ("'iterations'", ">= 0")),
    (_set("wall_time", float("nan")), ("'wall_time'", "finite")),
    (_set("message", None), ("'message'", "a string")),
    (_set("robot", 3), ("'robot'", "a string")),
    (_set("evaluations.nfev", "10"), ("'evaluations.nfev'", "integer")),
    (_set("solver", []), ("'solver'", "an object")),
    (_set("problem.periodic", "false"), ("'problem.periodic'", "true or false")),
    (_set("problem.stairs.rise", "0.2"), ("'problem.stairs.rise'", "a number")),
    (_set("problem.limits.mu", None), ("'problem.limits.mu'", "a number")),
    (_set("problem.q_start", [0.1, 0.2]), ("'problem.q_start'", "5 numbers")),
    (_set("problem.degree", 4.5), ("'problem.degree'", "an integer")),
    (_set("problem.colour", "red"), ("'problem' has unknown fields", "colour")),
    (_set("problem.duration", -1.0), ("'problem'", "duration")),
    (_t_scaled, ("'t'", "to 50 s", "duration 0.5 s")),
    (_t_reversed_middle, ("'t'", "decreases somewhere")),
    (_set("metrics.max_friction", "high"), ("'metrics.max_friction'", "'high'", "a number")),
    (_set("metrics.violations.torque", "0"), ("'metrics.violations.torque'", "a number")),
    (_set("metrics.max_abs_u", [1.0, 2.0]), ("'metrics.max_abs_u'", "4 numbers")),
    (_set("metrics.max_abs_dq", 0.5), ("'metrics.max_abs_dq'", "saved samples give")),
    (_set("cost", "cheap"), ("'cost'", "a number")),
    (_set("coefficients", [[0.0]]), ("'coefficients'", "'bernstein'")),
    (_set("robot_model", "rabbit"), ("robot_model", "expected an object")),
]


@pytest.mark.parametrize("edit, words", EDITS)
def test_a_hand_edited_field_is_refused_naming_file_field_and_value(
    original, tmp_path, edit, words
):
    edit(original)
    path = tmp_path / "solution.json"
    path.write_text(json.dumps(original))
    with pytest.raises(SolutionFileError) as err:
        rp.Solution.load(path)
    message = str(err.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    for w in words:
        assert w in message, message


def test_a_success_that_violates_a_limit_is_refused(original, tmp_path):
    original["success"] = True
    original["metrics"]["max_violation"] = 0.5
    (tmp_path / "solution.json").write_text(json.dumps(original))
    with pytest.raises(SolutionFileError, match="'success' = true but .*max_violation.* = 0.5"):
        rp.Solution.load(tmp_path)


def test_the_saved_file_loads_back_equal(walk, original):
    sol = rp.Solution.load(walk)
    assert sol.success is False and sol.to_dict()["metrics"] == original["metrics"]
    np.testing.assert_array_equal(sol.t, original["t"])


@pytest.mark.parametrize(
    "argv",
    [
        ["report", "d"],
        ["view", "d", "--html", "v.html"],
        ["simulate", "d", "--stairs", "1"],
    ],
)
def test_the_cli_refuses_a_string_success_and_a_text_metric_in_one_line(
    original, tmp_path, monkeypatch, capsys, argv
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "d").mkdir()
    original["success"] = "false"
    (tmp_path / "d" / "solution.json").write_text(json.dumps(original))
    assert main(argv) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "d/solution.json", "'success'", "'false'")
    original["success"] = False
    original["metrics"]["min_fz"] = "lots"
    (tmp_path / "d" / "solution.json").write_text(json.dumps(original))
    assert main(argv) == EXIT_BAD_INPUT
    one_error_line(capsys.readouterr().err, "'metrics.min_fz'", "'lots'")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d"]
    assert sorted(p.name for p in (tmp_path / "d").iterdir()) == ["solution.json"]


def test_the_real_report_of_a_non_numeric_metric_is_one_line(original, tmp_path):
    (tmp_path / "d").mkdir()
    original["metrics"]["max_abs_tau_v"] = "small"
    (tmp_path / "d" / "solution.json").write_text(json.dumps(original))
    r = cli("report", "d", cwd=tmp_path)
    assert r.returncode == EXIT_BAD_INPUT
    one_error_line(r.stderr, "d/solution.json", "'metrics.max_abs_tau_v'", "'small'")
    assert not (tmp_path / "d" / "report.html").exists()


@pytest.mark.parametrize(
    "content, words",
    [
        ("[" * 100_000 + "]" * 100_000, ("nested too deeply",)),
        ('{"format": "rabbit_pin.solution/1"}', ("'success'",)),
        (b"\xff\xfe garbage", ("not a readable JSON solution",)),
        ("NaN", ("not a rabbit_pin solution",)),
    ],
)
def test_hostile_contents_are_one_line(tmp_path, content, words):
    path = tmp_path / "solution.json"
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    with pytest.raises(SolutionFileError) as err:
        rp.Solution.load(path)
    for w in words:
        assert w in str(err.value)


def test_a_directory_named_solution_json_is_refused(tmp_path):
    (tmp_path / "d" / "solution.json").mkdir(parents=True)
    with pytest.raises(SolutionFileError, match="is a directory; expected a solution.json file"):
        rp.Solution.load(tmp_path / "d")


def test_to_dict_gives_copies(walk):
    sol = rp.Solution.load(walk)
    d = sol.to_dict()
    d["metrics"]["max_violation"] = 9.0
    d["solver"]["method"] = "edited"
    d["evaluations"]["nfev"] = -1
    d["robot_model"]["name"] = "edited"
    assert sol.metrics["max_violation"] != 9.0 and sol.solver["method"] != "edited"
    assert sol.evaluations["nfev"] >= 0 and sol.robot_model["name"] == "rabbit"
