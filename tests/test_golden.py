"""The README's commands against their golden outputs (tests/golden/, see tools/golden.py).

Optimizer paths differ between CPUs, so this compares what must hold anywhere: the exit code,
success, every limit met on the dense grid, and the cost within ``COST_RTOL`` of the golden one
(on the machine that wrote them the strict comparison of ``tools/golden.py --strict`` holds
to the last digit).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))
import golden  # noqa: E402

pytestmark = pytest.mark.slow

#: Relative cost tolerance across machines. trust-constr's rounds follow the CPU's
#: floating-point path: the single-start climb took 494 iterations to J = 495.98 on one
#: machine and 440 to 496.17 on another (0.04 %); the level walk, when its starts all failed
#: and the rounds decided, reached 572.71 on one and 574.20 on another (0.26 %).
COST_RTOL = 5e-3


@pytest.mark.parametrize("name", list(golden.COMMANDS))
def test_command_reproduces_its_golden_output(name, tmp_path):
    ref = json.loads((golden.GOLDEN / f"{name}.json").read_text())
    new = golden.run(name, tmp_path)
    assert new["exit_code"] == ref["exit_code"] == 0
    assert new["success"] and ref["success"], new["message"]
    assert new["metrics"]["max_violation"] <= 1e-6
    assert new["cost"] == pytest.approx(ref["cost"], rel=COST_RTOL)
    assert new["problem"] == ref["problem"]
    for key in ("max_abs_u_all", "max_abs_dq", "max_friction", "min_fz"):
        assert new["metrics"][key] == pytest.approx(ref["metrics"][key], rel=0.05, abs=1e-3), key
