"""Paper coordinates and points (``rabbit_pin.model.maps``, ``kinematics``, ``coordinates``):
the stance foot pinned, the points against Pinocchio's frames and the reference's closed form,
the joint sign conventions."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import (
    STANCES,
    biped_states,
    fd_jacobian,
    frame_xz,
    random_states,
)

import rabbit_pin as rp


@pytest.mark.parametrize("stance", STANCES)
def test_coordinates_pin_the_stance_foot(robot, stance):
    q, dq, ddq = random_states(5, 6)
    foot = np.array([0.3, -0.1])
    leg = robot.legs[stance]
    data = robot.model.createData()
    fid = robot.model.getFrameId(leg.foot_frame)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for i in range(6):
        x = robot.configuration(q[i], stance, foot)
        v = robot.velocity(q[i], dq[i], stance)
        a = robot.acceleration(q[i], dq[i], ddq[i], stance)
        pin.forwardKinematics(robot.model, data, x, v, a)
        pin.updateFramePlacements(robot.model, data)
        np.testing.assert_allclose(frame_xz(robot, x, leg.foot_frame), foot, atol=1e-12)
        vel = pin.getFrameVelocity(robot.model, data, fid, lwa).linear
        acc = pin.getFrameClassicalAcceleration(robot.model, data, fid, lwa).linear
        np.testing.assert_allclose(vel, 0.0, atol=1e-12)
        np.testing.assert_allclose(acc, 0.0, atol=1e-10)
        qb, dqb = robot.paper_coordinates(x, v, stance)
        np.testing.assert_allclose(qb, q[i], atol=1e-12)
        np.testing.assert_allclose(dqb, dq[i], atol=1e-12)


@pytest.mark.parametrize("stance", STANCES)
def test_paper_angles_and_points(robot, ref, stance):
    """Points against Pinocchio's frames and the reference's closed form; torso pitch = phi3."""
    q, dq, _ = random_states(6, 6)
    swing = robot.legs[rp.model.other_leg(stance)]
    for i in range(6):
        x = robot.configuration(q[i], stance)
        pts = robot.points(q[i], stance)
        for name, p in ref.points(q[i]).items():
            np.testing.assert_allclose(pts[name], p, atol=1e-12)
        np.testing.assert_allclose(pts["swing_foot"], frame_xz(robot, x, swing.foot_frame), 1e-12)
        np.testing.assert_allclose(pts["head"], frame_xz(robot, x, "head"), atol=1e-12)
        assert x[2] == pytest.approx(q[i, 0] - q[i, 1] - q[i, 2])
        sw = robot.swing_foot(q[i], dq[i], stance)
        num = fd_jacobian(lambda z: robot.points(z, stance)["swing_foot"], q[i])
        np.testing.assert_allclose(sw.jacobian, num, atol=1e-8)
        np.testing.assert_allclose(sw.velocity, num @ dq[i], atol=1e-8)


def test_joint_angles_follow_conventions(robot):
    q = np.array([0.1, 0.7, -0.4, 0.3, 1.1])
    for stance, swing in (("left", "right"), ("right", "left")):
        x = robot.configuration(q, stance)
        st, sw = robot.legs[stance], robot.legs[swing]
        assert x[st.hip_index] == pytest.approx(q[2])
        assert x[st.knee_index] == pytest.approx(q[1])
        assert x[sw.hip_index] == pytest.approx(-q[3])
        assert x[sw.knee_index] == pytest.approx(q[4])


def test_bolt_paper_coordinates_put_the_feet_where_pinocchio_does(bolt):
    q, _, _ = biped_states(5, 10)
    data = bolt.model.createData()
    for stance in STANCES:
        for i in range(10):
            x = bolt.configuration(q[i], stance, foot=(0.3, -0.1))
            pin.framesForwardKinematics(bolt.model, data, x)
            pts = bolt.points(q[i], stance)
            for leg, role in ((stance, "stance_foot"), (rp.model.other_leg(stance), "swing_foot")):
                t = data.oMf[bolt.model.getFrameId(bolt.legs[leg].foot_frame)].translation
                np.testing.assert_allclose([t[0], t[2]], pts[role] + [0.3, -0.1], atol=1e-12)


@pytest.mark.parametrize("name", ["robot", "bolt", "lopsided"])
@pytest.mark.parametrize("stance", STANCES)
def test_fixed_points_are_the_points_and_their_jacobians(request, name, stance):
    """FixedPoints (one complex product for a batch) against Biped.points_kinematics and
    central differences of Biped.points; points along a segment (body.segment_points) are
    the blend of its ends. RABBIT, Bolt (knees backward, locked joints), legs that differ."""
    from rabbit_pin.body import segment_points
    from rabbit_pin.model.coordinates import PAPER_POINTS

    biped = request.getfixturevalue(name)
    q, _, _ = biped_states(51, 7, knee_sign=biped.knee_direction)
    for lower, upper in (("swing_foot", "swing_knee"), ("hip", "head"), ("stance_knee", "hip")):
        fractions = (0.0, 0.3, 1.0)
        pos, jac = segment_points(biped, stance, lower, upper, fractions)(q)
        lo, hi = biped.points_kinematics((lower, upper), q, stance)
        for k, f in enumerate(fractions):
            want = lo.position + f * (hi.position - lo.position)
            want_jac = lo.jacobian + f * (hi.jacobian - lo.jacobian)
            np.testing.assert_allclose(pos[:, k].real, want[:, 0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(pos[:, k].imag, want[:, 1], rtol=0, atol=1e-12)
            np.testing.assert_allclose(jac[:, k].real, want_jac[:, 0], rtol=0, atol=1e-12)
            np.testing.assert_allclose(jac[:, k].imag, want_jac[:, 1], rtol=0, atol=1e-12)
    every = segment_points(biped, stance, "stance_foot", "head", (0.0,))
    assert every is segment_points(biped, stance, "stance_foot", "head", (0.0,))  # built once
    for name_ in PAPER_POINTS:
        (p, j) = segment_points(biped, stance, name_, name_, (0.0,))(q)
        for i in range(len(q)):
            num = fd_jacobian(lambda z, n=name_: biped.points(z, stance)[n], q[i])
            np.testing.assert_allclose(j[i, 0].real, num[0], rtol=0, atol=1e-8)
            np.testing.assert_allclose(j[i, 0].imag, num[1], rtol=0, atol=1e-8)
            np.testing.assert_allclose(p[i, 0].real, biped.points(q[i], stance)[name_][0])
