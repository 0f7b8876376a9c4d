"""The limit table (``rabbit_pin.limits``): rows against the quantities they bound."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.formulations import TimePolynomial


@pytest.fixture(scope="module")
def tr(robot):
    return TimePolynomial(robot, rp.ClimbProblem())


def test_linear_rows_are_the_speed_and_joint_limits(tr):
    z = tr.param.straight_line() + 0.3
    q, dq, _ = tr.param.sample(z, tr.grid_basis)
    lin = tr.linear_values(z)
    speed = lin.values[lin.kind == "speed"] * 10.0 + 10.0
    assert speed.max() == pytest.approx(np.abs(dq).max())
