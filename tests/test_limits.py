"""The limit table (``rabbit_pin.limits``): rows against the quantities they bound."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.limits import dense_check, required_clearance


@pytest.fixture(scope="module")
def tr(robot):
    return TimePolynomial(robot, rp.ClimbProblem())


def test_linear_rows_are_the_speed_and_joint_limits(tr):
    z = tr.param.straight_line() + 0.3
    q, dq, _ = tr.param.sample(z, tr.grid_basis)
    lin = tr.linear_values(z)
    speed = lin.values[lin.kind == "speed"] * 10.0 + 10.0
    assert speed.max() == pytest.approx(np.abs(dq).max())


def test_torque_rows_are_both_bounds_of_every_motor(robot, ref):
    """At each sample, the torque rows are (u_i - U)/U and (-u_i - U)/U of the independent
    model's torques: the upper and the lower bound of all four motors."""
    problem = rp.ClimbProblem(limits=rp.Limits(torque=80.0))
    tr = TimePolynomial(robot, problem)
    z = tr.param.straight_line() + 0.05 * np.random.default_rng(6).normal(size=tr.size)
    rows = tr.path_rows(z)
    torque = rows.select(rows.kind == "torque")
    q, dq, ddq = tr.param.sample(z, tr.grid_basis)
    u = ref.inverse_dynamics_batch(q, dq, ddq)[0][:, 1:]
    n = len(tr.grid)
    assert len(torque.values) == n * 8
    got = torque.values.reshape(n, 8)
    np.testing.assert_allclose(got[:, :4], (u - 80.0) / 80.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got[:, 4:], (-u - 80.0) / 80.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(torque.point, np.repeat(tr.grid, 8))
    assert np.all(torque.scale == 80.0)
    # the straight line needs -123 N m: only lower-bound rows are violated
    assert got[:, 4:].max() > 0.0 and got[:, :4].max() < 0.0
    # the dense check sees the same violation, in the same rows
    check = dense_check(tr, z, 1e-6)
    assert check.worst >= got.max() - 1e-12


def test_clearance_ramp(robot):
    """The required clearance: 0 at lift-off and touch-down, the full margin after
    clearance_ramp * T, linear in between, symmetric."""
    p = rp.ClimbProblem(limits=rp.Limits(clearance=0.02, clearance_ramp=0.2))
    T = p.duration
    t = np.array([0.0, 0.05, 0.1, 0.2, 0.25, 0.4, 0.45, 0.5])
    np.testing.assert_allclose(
        required_clearance(p, t, T), [0.0, 0.01, 0.02, 0.02, 0.02, 0.02, 0.01, 0.0], atol=1e-15
    )
