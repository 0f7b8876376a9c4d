"""The impact map and relabeling (``rabbit_pin.model.impact``): momentum invariants, the
independent model's impact, linearity in the pre-impact velocity (``ImpactMap``)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import (
    Q_END,
    Q_START,
    STANCES,
    random_states,
)

import rabbit_pin as rp
from rabbit_pin.model import ImpactMap


def angular_momentum_about(robot, x, v, point):
    data = robot.model.createData()
    hg = pin.computeCentroidalMomentum(robot.model, data, x, v)
    c = data.com[0]
    r = c - np.array([point[0], 0.0, point[1]])
    return hg.angular[1] + np.cross(r, hg.linear)[1]


def _check_invariants(robot, imp, q, stance):
    """The strike's physics: the striking foot at rest after it, the angular momentum about
    it conserved, the linear momentum jumping by the impulse, the new stance foot at rest in
    the new coordinates."""
    swing = robot.legs[rp.model.other_leg(stance)]
    striking = robot.points(q, stance)["swing_foot"]
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, imp.q_pin, imp.v_plus)
    pin.updateFramePlacements(robot.model, data)
    fid = robot.model.getFrameId(swing.foot_frame)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    np.testing.assert_allclose(
        pin.getFrameVelocity(robot.model, data, fid, lwa).linear, 0.0, atol=1e-10
    )
    before = angular_momentum_about(robot, imp.q_pin, imp.v_minus, striking)
    after = angular_momentum_about(robot, imp.q_pin, imp.v_plus, striking)
    assert after == pytest.approx(before, rel=1e-10, abs=1e-10)
    dp = (
        pin.computeCentroidalMomentum(robot.model, data, imp.q_pin, imp.v_plus).linear
        - pin.computeCentroidalMomentum(robot.model, data, imp.q_pin, imp.v_minus).linear
    )
    np.testing.assert_allclose(dp[[0, 2]], imp.impulse, atol=1e-9)
    assert imp.stance == rp.model.other_leg(stance)
    np.testing.assert_allclose(
        robot.velocity(imp.q, imp.dq, imp.stance)[:2] + 0.0, imp.v_plus[:2], atol=1e-10
    )


@pytest.mark.parametrize("stance", STANCES)
def test_impact_invariants(robot, ref, stance):
    q, dq, _ = random_states(11, 4)
    q[0] = Q_END
    for i in range(4):
        imp = robot.impact(q[i], dq[i], stance)
        _check_invariants(robot, imp, q[i], stance)
        dq7, impulse_ref = ref.impact(q[i], dq[i])
        np.testing.assert_allclose(imp.impulse, impulse_ref, rtol=1e-9, atol=1e-9)
        # relabeled post-impact velocity: (dphi5, dq5, -dq4, -dq3, dq2) of the reference
        d = dq7[2:]
        expected = np.array([d[0] - d[1] - d[2] - d[3] + d[4], d[4], -d[3], -d[2], d[1]])
        np.testing.assert_allclose(imp.dq, expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("stance", STANCES)
def test_impact_of_legs_that_differ(lopsided, stance):
    """A robot whose right tibia is 5 cm longer: the strike of either stance keeps its
    invariants, the two stances' strikes differ, and ImpactMap.at is the stance's own map."""
    q, dq, _ = random_states(12, 3)
    other = rp.model.other_leg(stance)
    for i in range(3):
        imp = lopsided.impact(q[i], dq[i], stance)
        _check_invariants(lopsided, imp, q[i], stance)
        assert np.abs(imp.impulse - lopsided.impact(q[i], dq[i], other).impulse).max() > 1e-3
        m = ImpactMap.at(lopsided, q[i], stance)
        np.testing.assert_allclose(m.L @ dq[i], imp.dq, atol=1e-10)
        np.testing.assert_allclose(m.K @ dq[i], imp.impulse, atol=1e-9)
        np.testing.assert_allclose(m.q_plus, imp.q, atol=1e-12)


@pytest.mark.parametrize("stance", STANCES)
def test_relabeling_table2(robot, stance):
    np.testing.assert_allclose(robot.relabel(Q_END, stance), Q_START, atol=1e-12)
    np.testing.assert_allclose(robot.relabel(Q_START, stance), Q_END, atol=1e-12)
    np.testing.assert_allclose(robot.impact(Q_END, np.zeros(5), stance).q, Q_START, atol=1e-12)
    np.testing.assert_allclose(robot.points(Q_START, stance)["swing_foot"], [-0.4, -0.2], atol=2e-5)
    np.testing.assert_allclose(robot.points(Q_END, stance)["swing_foot"], [0.4, 0.2], atol=2e-5)


def test_impact_is_linear_in_the_pre_impact_velocity(robot):
    q = np.array(rp.ClimbProblem().q_end)
    imp = ImpactMap.at(robot, q, "left")
    rng = np.random.default_rng(3)
    for _ in range(5):
        dq = rng.normal(size=5)
        ref = robot.impact(q, dq, "left")
        assert np.allclose(imp.L @ dq, ref.dq, atol=1e-10)
        assert np.allclose(imp.K @ dq, ref.impulse, atol=1e-9)
        assert np.allclose(imp.V @ dq, ref.liftoff_velocity, atol=1e-10)
        np.testing.assert_allclose(imp.q_plus, ref.q, atol=1e-12)  # relabeled configuration
    np.testing.assert_allclose(imp.q_plus, robot.relabel(q, "left"), atol=1e-12)


def test_impact_takes_one_state_and_names_what_is_wrong(robot):
    """One pre-impact state only: a wrong shape names q or dq, a batch is refused with both
    shapes; the module function strikes with the right foot of a left stance by default, and
    reports the Pinocchio state it started from."""
    from rabbit_pin.model import impact as impact_module

    ok = np.array(Q_END)
    with pytest.raises(rp.InvalidArgumentError, match=r"^q has shape \(3,\)"):
        robot.impact(np.zeros(3), np.zeros(5))
    with pytest.raises(rp.InvalidArgumentError, match=r"^dq has shape \(3,\)"):
        robot.impact(ok, np.zeros(3))
    with pytest.raises(
        rp.InvalidArgumentError,
        match=r"impact takes one state: q \(2, 5\), dq \(2, 5\); expected \(5,\) each",
    ):
        robot.impact(np.zeros((2, 5)), np.zeros((2, 5)))
    dq = np.random.default_rng(2).normal(size=5)
    imp = impact_module.impact(robot, ok, dq)
    want = robot.impact(ok, dq, "left")
    assert imp.stance == "right" == want.stance
    np.testing.assert_array_equal(imp.dq, want.dq)
    np.testing.assert_allclose(imp.q_pin, robot.configuration(ok, "left"), atol=1e-15)
    np.testing.assert_allclose(imp.v_minus, robot.velocity(ok, dq, "left"), atol=1e-15)
