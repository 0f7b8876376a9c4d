"""The command line (``rabbit_pin.cli``): bad requests exit with one line, ``info``, the exit
code of a failed solve."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
from helpers import BOLT_SPEC
from urdf_edits import (
    knee_axis_x,
    leg_without_foot,
    malformed_xml,
    mass_five,
    missing_file,
    prismatic_knee,
    root_not_robot,
)

import rabbit_pin as rp
from rabbit_pin.cli import main


def test_cli_rejects_bad_requests(capsys):
    for argv in (
        ["climb", "--duration", "0"],
        ["climb", "--mu", "-1"],
        ["climb", "--degree", "1"],
        ["climb", "--rise", "1.5"],
        ["climb", "--tread", "nan"],
    ):
        assert main(argv) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("rabbit-pin climb: error:"), err


def test_iteration_limit_is_reported_as_failure(tmp_path, capsys):
    code = main(["climb", "--maxiter", "3", "--output", str(tmp_path), "--no-figures", "-q"])
    assert code == 2
    assert "FAILED" in capsys.readouterr().err
    sol = rp.Solution.load(tmp_path)
    assert not sol.success and "did not converge" in sol.message


def test_view_rejects_missing_or_corrupt_solution(tmp_path, capsys):
    assert main(["view", str(tmp_path)]) == 1
    (tmp_path / "solution.json").write_text('{"t": [0, 1]')
    assert main(["view", str(tmp_path)]) == 1
    (tmp_path / "solution.json").write_text('{"format": "rabbit_pin.solution/1", "t": [0]}')
    assert main(["view", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(e.startswith("rabbit-pin view: error:") for e in err), err


def test_simulate_and_view_reject_bad_requests(paper, tmp_path, capsys):
    paper.save(tmp_path)
    assert main(["simulate", str(tmp_path), "--stairs", "0"]) == 1
    assert main(["view", str(tmp_path / "nowhere"), "--simulation"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2
    assert "--stairs 0" in err[0] and "simulation.json" in err[1]


def test_bad_sweep_arguments_exit_with_one_line(tmp_path, capsys):
    assert main(["sweep", "--rise", "0:1", "-o", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "start:stop:count" in err[0]
    assert main(["sweep", "--scheduler", "tcp://127.0.0.1:1", "-o", str(tmp_path)]) == 1
    assert "cannot reach the Dask scheduler" in capsys.readouterr().err
    missing = tmp_path / "no_such_robot.urdf"
    assert main(["sweep", "--robot", str(missing), "-o", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no_such_robot.urdf" in err[0]


def test_cli_info_bolt(capfd):
    assert main(["info", "--robot", "bolt"]) == 0
    out, err = capfd.readouterr()
    assert "FL_HFE" in out and "FR_FOOT" in out and "total 1.254 kg" in out and err == ""


def test_cli_bad_spec_is_one_line(tmp_path, capfd):
    spec = tmp_path / "bad.toml"
    spec.write_text(BOLT_SPEC.replace('"FL_KFE"', '"FL_KNEE"'))
    code = main(["climb", "--robot", "bolt", "--spec", str(spec), "--output", str(tmp_path)])
    out, err = capfd.readouterr()
    assert code == 1
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("rabbit-pin climb: error:"), err
    assert "FL_KNEE" in lines[0] and "candidates" in lines[0]


@pytest.mark.parametrize(
    "make_bad",
    [
        missing_file,
        malformed_xml,
        root_not_robot,
        mass_five,
        prismatic_knee,
        knee_axis_x,
        leg_without_foot,
    ],
)
def test_cli_info_bad_urdf(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], make_bad: Callable[[Path], Path]
) -> None:
    # capfd rather than capsys: it also sees what C++ code (urdfdom) would print to fd 2.
    path = make_bad(tmp_path)
    code = main(["info", "--urdf", str(path)])
    out, err = capfd.readouterr()
    assert code != 0
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("rabbit-pin info: error:"), err
    assert str(path) in lines[0]
    assert "Traceback" not in err


def test_cli_info_default(capfd: pytest.CaptureFixture[str]) -> None:
    code = main(["info"])
    out, err = capfd.readouterr()
    assert code == 0
    assert err == ""
    assert "rabbit" in out
    assert "total 40.000 kg" in out
    assert "left_hip" in out and "right_knee" in out
