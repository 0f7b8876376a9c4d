"""The README's commands against their golden outputs (tests/golden/, see tools/golden.py).

Optimizer paths differ between CPUs, so this compares what must hold anywhere: the exit code,
success, every limit met on the dense grid, and the cost within ``COST_RTOL`` of the golden one
(on the machine that wrote them the strict comparison of ``tools/golden.py --strict`` holds
to the last digit). The README's default climb is compared in the fast suite (solved once per
test run, the ``default_climb`` fixture); every command, each solved afresh, is slow.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
import golden  # noqa: E402

#: Relative cost tolerance across machines. trust-constr's rounds follow the CPU's
#: floating-point path: the single-start climb took 494 iterations to J = 495.98 on one
#: machine and 440 to 496.17 on another (0.04 %); the level walk, when its starts all failed
#: and the rounds decided, reached 572.71 on one and 574.20 on another (0.26 %).
COST_RTOL = 5e-3


#: The main metrics, each within 5 % (or 1e-3 absolute) of the golden run's.
MAIN_METRICS = ("max_abs_u_all", "max_abs_dq", "max_friction", "min_fz")


def assert_reproduces(new: dict, ref: dict) -> None:
    """What must hold on any machine between a run (``new``) and its golden output."""
    assert new["exit_code"] == ref["exit_code"] == 0
    assert new["success"] and ref["success"], new["message"]
    assert new["metrics"]["max_violation"] <= 1e-6
    assert new["cost"] == pytest.approx(ref["cost"], rel=COST_RTOL)
    assert new["problem"] == ref["problem"]
    assert len(new["t"]) == len(ref["t"])  # the dense grid, not the optimizer's samples
    for key in MAIN_METRICS:
        assert new["metrics"][key] == pytest.approx(ref["metrics"][key], rel=0.05, abs=1e-3), key


@pytest.mark.xdist_group("default_climb")  # one solve of the climb per run
def test_the_default_climb_reproduces_its_golden_output(default_climb):
    """The README's ``rabbit-pin climb`` (solved once per run, figures and all) against
    tests/golden/climb.json, in the fast suite."""
    code, _, out = default_climb
    new = {**json.loads((out / "solution.json").read_text()), "exit_code": code}
    assert_reproduces(new, json.loads((golden.GOLDEN / "climb.json").read_text()))
    assert golden.COMMANDS["climb"] == ["climb"]  # the fixture runs the golden command


@pytest.mark.slow
@pytest.mark.parametrize("name", list(golden.COMMANDS))
def test_command_reproduces_its_golden_output(name, tmp_path):
    ref = json.loads((golden.GOLDEN / f"{name}.json").read_text())
    assert_reproduces(golden.run(name, tmp_path), ref)
