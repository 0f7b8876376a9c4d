"""Core model: Pinocchio contact dynamics against an independent derivation and invariants."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from reference_model import reference_biped

import rabbit_pin as rp

STANCES = ("left", "right")
Q_START = np.array([0.2618, 1.3140, -1.2267, -0.0219, 0.0])
Q_END = np.array([0.1964, 0.0, 0.0219, 1.2267, 1.3140])


@pytest.fixture(scope="module")
def robot() -> rp.Biped:
    return rp.load_rabbit()


@pytest.fixture(scope="module")
def ref():
    return reference_biped()


def random_states(seed: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.2, 1.2, (n, 5))
    q[:, 1] = rng.uniform(0.0, 2.0, n)  # knees bent the human way
    q[:, 4] = rng.uniform(0.0, 2.0, n)
    return q, rng.normal(0.0, 3.0, (n, 5)), rng.normal(0.0, 20.0, (n, 5))


def frame_xz(robot, x, name):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, x)
    t = data.oMf[robot.model.getFrameId(name)].translation
    return np.array([t[0], t[2]])


@pytest.mark.parametrize("stance", STANCES)
def test_inverse_dynamics_matches_independent_lagrangian(robot, ref, stance):
    q, dq, ddq = random_states(1, 60)
    out = robot.inverse_dynamics(q, dq, ddq, stance)
    tau_ref, grf_ref = ref.inverse_dynamics_batch(q, dq, ddq)
    scale_tau = np.abs(tau_ref).max(axis=1, keepdims=True)
    scale_grf = np.abs(grf_ref).max(axis=1, keepdims=True)
    np.testing.assert_array_less(np.abs(out.u - tau_ref[:, 1:]) / scale_tau, 1e-8)
    np.testing.assert_array_less(np.abs(out.tau_v - tau_ref[:, 0]) / scale_tau[:, 0], 1e-8)
    np.testing.assert_array_less(np.abs(out.grf - grf_ref) / scale_grf, 1e-8)


def test_single_sample_and_batch_shapes_agree(robot):
    q, dq, ddq = random_states(2, 4)
    batch = robot.inverse_dynamics(q, dq, ddq, derivatives=True)
    one = robot.inverse_dynamics(q[2], dq[2], ddq[2], derivatives=True)
    assert one.u.shape == (4,) and one.tau_v.shape == () and one.grf.shape == (2,)
    assert batch.u.shape == (4, 4) and batch.tau_v.shape == (4,) and batch.grf.shape == (4, 2)
    assert one.dtau_dq.shape == (5, 5) and batch.dgrf_da.shape == (4, 2, 5)
    np.testing.assert_allclose(one.tau, batch.tau[2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(one.dtau_dq, batch.dtau_dq[2], rtol=0, atol=1e-10)


@pytest.mark.parametrize("stance", STANCES)
def test_statics(robot, stance):
    q, _, _ = random_states(3, 10)
    zero = np.zeros_like(q)
    out = robot.inverse_dynamics(q, zero, zero, stance)
    weight = robot.total_mass * 9.81
    np.testing.assert_allclose(out.grf, np.tile([0.0, weight], (10, 1)), atol=1e-9)
    data = robot.model.createData()
    for i in range(10):
        x = robot.configuration(q[i], stance)  # stance foot at the origin
        com = pin.centerOfMass(robot.model, data, x)
        # the ground must hold the gravity moment about the foot: tau_v = -m g x_com
        assert out.tau_v[i] == pytest.approx(-weight * com[0], rel=1e-10, abs=1e-9)


@pytest.mark.parametrize("stance", STANCES)
def test_power_balance_along_a_smooth_trajectory(robot, stance):
    t = np.linspace(0.0, 0.5, 2001)
    a = np.array([0.3, 1.0, -0.8, 0.4, 0.7])
    b = np.array([0.2, -0.5, 0.6, 0.9, 0.4])
    w = np.array([3.0, 5.0, 4.0, 7.0, 6.0])
    q = a + b * np.sin(w * t[:, None] + 0.3)
    dq = b * w * np.cos(w * t[:, None] + 0.3)
    ddq = -b * w**2 * np.sin(w * t[:, None] + 0.3)
    out = robot.inverse_dynamics(q, dq, ddq, stance)
    power = np.einsum("ni,ni->n", out.tau, dq)
    data = robot.model.createData()
    x, v = robot.configuration(q, stance), robot.velocity(q, dq, stance)
    energy = np.array(
        [
            pin.computeKineticEnergy(robot.model, data, x[i], v[i])
            + pin.computePotentialEnergy(robot.model, data, x[i])
            for i in range(len(t))
        ]
    )
    dE = np.gradient(energy, t, edge_order=2)
    inner = slice(5, -5)
    err = np.abs(dE[inner] - power[inner]).max()
    assert err < 1e-5 * np.abs(power).max()


def fd_jacobian(f, x, h=1e-6):
    cols = [(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))]
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("stance", STANCES)
def test_inverse_dynamics_derivatives_against_finite_differences(robot, stance):
    q, dq, ddq = random_states(4, 5)
    out = robot.inverse_dynamics(q, dq, ddq, stance, derivatives=True)
    for i in range(5):
        args = [q[i], dq[i], ddq[i]]
        for k, name in enumerate(("q", "v", "a")):

            def f(x, k=k, args=args):
                a = list(args)
                a[k] = x
                res = robot.inverse_dynamics(*a, stance)
                return np.concatenate((res.tau, res.grf))

            num = fd_jacobian(f, args[k])
            ana = np.concatenate(
                (getattr(out, f"dtau_d{name}")[i], getattr(out, f"dgrf_d{name}")[i])
            )
            scale = max(1.0, np.abs(num).max())
            assert np.abs(num - ana).max() < 1e-6 * scale, (stance, name, i)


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


@pytest.mark.parametrize("stance", STANCES)
def test_forward_then_inverse_round_trip(robot, stance):
    q, dq, _ = random_states(7, 8)
    rng = np.random.default_rng(8)
    u = rng.normal(0.0, 40.0, (8, 4))
    fwd = robot.forward_dynamics(q, dq, u, stance)
    back = robot.inverse_dynamics(q, dq, fwd.ddq, stance)
    np.testing.assert_allclose(back.u, u, atol=1e-8)
    np.testing.assert_allclose(back.tau_v, 0.0, atol=1e-8)
    np.testing.assert_allclose(back.grf, fwd.grf, atol=1e-8)


@pytest.mark.parametrize("stance", STANCES)
def test_forward_dynamics_against_pinocchio_contact_kkt(robot, stance):
    """Independent route: CRBA + nonLinearEffects + Pinocchio's own contact Jacobian (KKT)."""
    q, dq, _ = random_states(9, 5)
    u = np.random.default_rng(10).normal(0.0, 40.0, (5, 4))
    model, data = robot.model, robot.model.createData()
    leg = robot.legs[stance]
    fid = model.getFrameId(leg.foot_frame)
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    fwd = robot.forward_dynamics(q, dq, u, stance)
    for i in range(5):
        x, v = robot.configuration(q[i], stance), robot.velocity(q[i], dq[i], stance)
        # joint torques: u = (stance knee, stance hip, -swing hip, swing knee) (CONVENTIONS)
        tau = np.zeros(model.nv)
        sw = robot.legs[rp.model.other_leg(stance)]
        tau[leg.knee_index], tau[leg.hip_index] = u[i, 0], u[i, 1]
        tau[sw.hip_index], tau[sw.knee_index] = -u[i, 2], u[i, 3]
        M = pin.crba(model, data, x)
        h = pin.nonLinearEffects(model, data, x, v)
        pin.computeJointJacobians(model, data, x)
        pin.forwardKinematics(model, data, x, v, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, fid, lwa)[[0, 2]]
        gamma = pin.getFrameClassicalAcceleration(model, data, fid, lwa).linear[[0, 2]]
        kkt = np.block([[M, -J.T], [J, np.zeros((2, 2))]])
        sol = np.linalg.solve(kkt, np.concatenate((tau - h, -gamma)))
        a, f = sol[: model.nv], sol[model.nv :]
        np.testing.assert_allclose(f, fwd.grf[i], rtol=1e-9, atol=1e-8)
        _, ddq = robot.paper_coordinates(x, a, stance)
        np.testing.assert_allclose(ddq, fwd.ddq[i], rtol=1e-9, atol=1e-8)


def angular_momentum_about(robot, x, v, point):
    data = robot.model.createData()
    hg = pin.computeCentroidalMomentum(robot.model, data, x, v)
    c = data.com[0]
    r = c - np.array([point[0], 0.0, point[1]])
    return hg.angular[1] + np.cross(r, hg.linear)[1]


@pytest.mark.parametrize("stance", STANCES)
def test_impact_invariants(robot, ref, stance):
    q, dq, _ = random_states(11, 4)
    q[0] = Q_END
    for i in range(4):
        imp = robot.impact(q[i], dq[i], stance)
        swing = robot.legs[rp.model.other_leg(stance)]
        striking = robot.points(q[i], stance)["swing_foot"]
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
        # linear momentum jumps by the impulse
        dp = (
            pin.computeCentroidalMomentum(robot.model, data, imp.q_pin, imp.v_plus).linear
            - pin.computeCentroidalMomentum(robot.model, data, imp.q_pin, imp.v_minus).linear
        )
        np.testing.assert_allclose(dp[[0, 2]], imp.impulse, atol=1e-9)
        dq7, impulse_ref = ref.impact(q[i], dq[i])
        np.testing.assert_allclose(imp.impulse, impulse_ref, rtol=1e-9, atol=1e-9)
        # relabeled post-impact velocity: (dphi5, dq5, -dq4, -dq3, dq2) of the reference
        d = dq7[2:]
        expected = np.array([d[0] - d[1] - d[2] - d[3] + d[4], d[4], -d[3], -d[2], d[1]])
        np.testing.assert_allclose(imp.dq, expected, rtol=1e-9, atol=1e-9)
        assert imp.stance == rp.model.other_leg(stance)
        # the new stance foot is at rest in the new coordinates
        np.testing.assert_allclose(
            robot.velocity(imp.q, imp.dq, imp.stance)[:2] + 0.0, imp.v_plus[:2], atol=1e-10
        )


@pytest.mark.parametrize("stance", STANCES)
def test_relabeling_table2(robot, stance):
    np.testing.assert_allclose(robot.relabel(Q_END, stance), Q_START, atol=1e-12)
    np.testing.assert_allclose(robot.relabel(Q_START, stance), Q_END, atol=1e-12)
    np.testing.assert_allclose(robot.impact(Q_END, np.zeros(5), stance).q, Q_START, atol=1e-12)
    np.testing.assert_allclose(robot.points(Q_START, stance)["swing_foot"], [-0.4, -0.2], atol=2e-5)
    np.testing.assert_allclose(robot.points(Q_END, stance)["swing_foot"], [0.4, 0.2], atol=2e-5)


def test_model_reads_table1(robot):
    assert robot.total_mass == pytest.approx(40.0)
    assert robot.torso_mass == pytest.approx(20.0)
    assert robot.torso_length == pytest.approx(0.625)
    for leg in robot.legs.values():
        assert (leg.femur_length, leg.tibia_length) == pytest.approx((0.4, 0.4))
        assert (leg.femur_mass, leg.tibia_mass) == pytest.approx((6.8, 3.2))
    assert [robot.model.names[i] for i in (1, 2, 3)] == ["base_x", "base_z", "base_pitch"]
    assert robot.legs["left"].foot_frame == "left_foot"
    assert len(robot.visual_model.geometryObjects) > 0
    lim = robot.joint_limits["left_knee"]
    assert lim.lower == 0.0 and lim.effort == 150.0 and lim.velocity == 10.0


def test_bad_arguments_raise_specific_errors(robot):
    with pytest.raises(rp.InvalidArgumentError, match="shape"):
        robot.inverse_dynamics(np.zeros(4), np.zeros(5), np.zeros(5))
    with pytest.raises(rp.InvalidArgumentError, match="stance"):
        robot.inverse_dynamics(np.zeros(5), np.zeros(5), np.zeros(5), stance="middle")
    with pytest.raises(rp.InvalidArgumentError, match="NaN"):
        robot.points(np.array([0, np.nan, 0, 0, 0]))
