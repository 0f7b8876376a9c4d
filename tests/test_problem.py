"""Problems and limits (``rabbit_pin.problem``): validation, the boundary configurations of
any stairs and robot, limits from a URDF."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.postures import boundary_configurations
from rabbit_pin.problem import TABLE2_END, TABLE2_START


def test_boundary_configurations_reproduce_table2(robot):
    q0, q1 = boundary_configurations(robot, rp.Stairs(0.4, 0.2))
    np.testing.assert_allclose(q0, TABLE2_START, atol=1e-4)
    np.testing.assert_allclose(q1, TABLE2_END, atol=1e-4)


@pytest.mark.parametrize("rise", [-0.2, 0.0, 0.1])
def test_boundary_configurations_for_other_stairs(robot, rise):
    p = rp.stair_problem(robot, rise=rise)
    st = rp.Stairs(0.4, rise)
    pts0 = robot.points(np.array(p.q_start))
    pts1 = robot.points(np.array(p.q_end))
    np.testing.assert_allclose(pts0["swing_foot"], st.start_foot, atol=1e-12)
    np.testing.assert_allclose(pts1["swing_foot"], st.end_foot, atol=1e-12)
    np.testing.assert_allclose(robot.relabel(np.array(p.q_end)), p.q_start, atol=1e-12)


def test_five_link_walker_boundary_configurations_reach_the_treads(walker_urdf):
    robot = rp.load_biped(walker_urdf)
    problem = rp.stair_problem(robot, rise=0.15, tread=0.4, limits=rp.limits_for(robot))
    start = robot.points(np.array(problem.q_start))["swing_foot"]
    end = robot.points(np.array(problem.q_end))["swing_foot"]
    np.testing.assert_allclose(start, [-0.4, -0.15], atol=1e-12)
    np.testing.assert_allclose(end, [0.4, 0.15], atol=1e-12)
    assert problem.limits.torque == 150.0 and problem.limits.speed == 10.0  # from its URDF


def test_bolt_limits_come_from_its_urdf(bolt):
    lim = rp.limits_for(bolt)
    assert (lim.torque, lim.speed) == (1000.0, 1000.0)
    assert (lim.normal_force, lim.tau_v) == (0.3, 0.01)  # the built-in spec's defaults
    assert lim.knee == (-2.6, 0.0)  # knees bent backward, as on the robot
    assert rp.limits_for(bolt, torque=2.0).torque == 2.0


def test_bolt_boundary_configurations_bend_its_knees_backward(bolt):
    problem = rp.stair_problem(bolt, rise=0.05, tread=0.10, limits=rp.limits_for(bolt))
    for q in (problem.q_start, problem.q_end):
        assert q[1] <= 1e-12 and q[4] <= 1e-12  # paper knee flexions: backward is negative
    q0 = np.array(problem.q_start)
    pts = bolt.points(q0)
    np.testing.assert_allclose(pts["swing_foot"], [-0.10, -0.05], atol=1e-12)
    np.testing.assert_allclose(bolt.points(np.array(problem.q_end))["swing_foot"], [0.1, 0.05])
    # the bent (stance) knee lies behind the foot-hip line, Bolt's bird-like posture
    foot, knee, hip = pts["stance_foot"], pts["stance_knee"], pts["hip"]
    d, k = hip - foot, knee - foot
    assert d[0] * k[1] - d[1] * k[0] > 0.01 * np.dot(d, d)  # k is left of d: behind it
    # the same robot with knee = "forward" bends the other way
    fwd = rp.load_biped("bolt", spec={"knee": "forward"})
    assert rp.stair_problem(fwd, rise=0.05, tread=0.10).q_start[1] > 0.5


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"duration": 0.0}, "duration"),
        ({"duration": -1.0}, "duration"),
        ({"degree": 1}, "degree"),
        ({"duration": float("nan")}, "finite"),
        ({"q_start": (0.0, 0.0, float("inf"), 0.0, 0.0)}, "q_start"),
        ({"stance": "middle"}, "stance"),
        ({"zero_dynamics": "exact-ish"}, "zero_dynamics"),
    ],
)
def test_invalid_problems_fail_before_solving(kwargs, match):
    with pytest.raises(rp.InvalidArgumentError, match=match):
        rp.ClimbProblem(**kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [({"mu": 0.0}, "mu"), ({"mu": -1.0}, "mu"), ({"torque": float("nan")}, "finite")],
)
def test_invalid_limits(kwargs, match):
    with pytest.raises(rp.InvalidArgumentError, match=match):
        rp.Limits(**kwargs)


def test_unreachable_rise(robot):
    with pytest.raises(rp.InvalidArgumentError, match="out of reach"):
        rp.stair_problem(robot, rise=1.5)
    with pytest.raises(rp.InvalidArgumentError, match="swing foot"):
        TimePolynomial(
            robot, rp.ClimbProblem(stairs=rp.Stairs(0.4, 0.3))
        )  # Table 2 ends, wrong stairs
