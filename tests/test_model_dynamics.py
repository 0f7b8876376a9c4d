"""Contact inverse and forward dynamics (``rabbit_pin.model.dynamics``) of RABBIT, Bolt and the
five-link walker against independent derivations (the sympy reference model, Pinocchio's own
contact KKT, momentum balance) and invariants."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from five_link_urdf import HZD_WALKER
from helpers import (
    STANCES,
    _foot_contact,
    _ground_torque_row,
    _pin_state,
    assert_matches_reference,
    biped_states,
    fd_jacobian,
    floating_inverse_dynamics,
    random_states,
)
from lxml import etree
from reference_model import PlanarBipedParams, ReferenceBiped

import rabbit_pin as rp
from rabbit_pin.model.spec import bolt_urdf_path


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


@pytest.mark.parametrize("stance", STANCES)
def test_inverse_dynamics_derivatives_against_finite_differences(robot, stance):
    _derivatives_against_finite_differences(robot, stance, *random_states(4, 5))


def _derivatives_against_finite_differences(biped, stance, q, dq, ddq):
    """d (tau, grf) / d (q, dq, ddq) of ``biped.inverse_dynamics`` at each sample against
    central differences of its values (within 1e-6 of their scale)."""
    out = biped.inverse_dynamics(q, dq, ddq, stance, derivatives=True)
    for i in range(len(q)):
        args = [q[i], dq[i], ddq[i]]
        for k, var in enumerate(("q", "v", "a")):

            def f(x, k=k, args=args):
                a = list(args)
                a[k] = x
                res = biped.inverse_dynamics(*a, stance)
                return np.concatenate((res.tau, res.grf))

            num = fd_jacobian(f, args[k])
            ana = np.concatenate((getattr(out, f"dtau_d{var}")[i], getattr(out, f"dgrf_d{var}")[i]))
            assert np.abs(num - ana).max() < 1e-6 * max(1.0, np.abs(num).max()), (stance, var, i)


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


def test_bad_arguments_raise_specific_errors(robot):
    with pytest.raises(rp.InvalidArgumentError, match="shape"):
        robot.inverse_dynamics(np.zeros(4), np.zeros(5), np.zeros(5))
    with pytest.raises(rp.InvalidArgumentError, match="stance"):
        robot.inverse_dynamics(np.zeros(5), np.zeros(5), np.zeros(5), stance="middle")
    with pytest.raises(rp.InvalidArgumentError, match="NaN"):
        robot.points(np.array([0, np.nan, 0, 0, 0]))


def test_each_bad_argument_is_named_in_its_error(robot):
    """A wrong shape names the argument that has it (q, dq, ddq, u), and mismatched sample
    counts are refused with the counts, by the inverse and the forward dynamics alike."""
    ok, bad = np.zeros(5), np.zeros(3)
    for i, name in enumerate(("q", "dq", "ddq")):
        args = [ok, ok, ok]
        args[i] = bad
        with pytest.raises(rp.InvalidArgumentError, match=rf"^{name} has shape \(3,\)"):
            robot.inverse_dynamics(*args)
    with pytest.raises(rp.InvalidArgumentError, match=r"^u has shape \(3,\)"):
        robot.forward_dynamics(ok, ok, bad)
    two, three = np.zeros((2, 5)), np.zeros((3, 5))
    with pytest.raises(
        rp.InvalidArgumentError, match=r"q, dq, ddq have shapes \(2, 5\), \(3, 5\), \(2, 5\)"
    ):
        robot.inverse_dynamics(two, three, two)
    with pytest.raises(rp.InvalidArgumentError, match="u has 3 samples; expected 2 like q"):
        robot.forward_dynamics(two, two, np.zeros((3, 4)))


def test_module_functions_default_to_the_left_stance_and_no_ankle_torque(robot):
    """``rabbit_pin.model.dynamics``'s functions called without the optional arguments: the
    left leg stands, no derivatives, tau_v = 0, and one sample in gives one sample out."""
    from rabbit_pin.model import dynamics

    q, dq, ddq = random_states(3, 4)
    out = dynamics.inverse_dynamics(robot, q, dq, ddq)
    want = robot.inverse_dynamics(q, dq, ddq, "left", derivatives=False)
    np.testing.assert_array_equal(out.tau, want.tau)
    assert out.dtau_dq is None and out.dgrf_da is None
    u = out.u
    fwd = dynamics.forward_dynamics(robot, q, dq, u)
    np.testing.assert_allclose(fwd.ddq, robot.forward_dynamics(q, dq, u, "left", 0.0).ddq)
    back = dynamics.forward_dynamics(robot, q, dq, u, "left", out.tau_v)
    np.testing.assert_allclose(back.ddq, ddq, rtol=1e-8, atol=1e-8)
    assert np.abs(fwd.ddq - ddq).max() > 1.0  # tau_v = 0 is another motion
    one = dynamics.forward_dynamics(robot, q[0], dq[0], u[0], "left", out.tau_v[0])
    assert one.ddq.shape == (5,) and one.grf.shape == (2,)
    np.testing.assert_allclose(one.ddq, ddq[0], rtol=1e-8, atol=1e-8)
    M = dynamics.mass_matrix(robot, q)
    np.testing.assert_array_equal(M, dynamics.mass_matrix(robot, q, "left"))


def test_five_link_walker_matches_independent_lagrangian(walker_urdf):
    robot = rp.load_biped(walker_urdf)  # legs, feet and head found automatically
    assert robot.name == "hzd_walker"
    assert robot.total_mass == pytest.approx(32.0)
    assert robot.torso_length == pytest.approx(0.625)
    assert robot.legs["left"].hip_joint == "jl1" and robot.legs["right"].foot_frame == "toe_r"
    # the right knee turns about -y: the map flips its sign instead of the user
    assert robot.legs["right"].knee_axis == -1.0
    assert_matches_reference(robot, ReferenceBiped(HZD_WALKER), seed=11, tol=1e-8)


def test_five_link_walker_reference_is_not_rabbit(walker_urdf):
    """The check above can fail: the same states through RABBIT's parameters disagree."""
    robot = rp.load_biped(walker_urdf)
    q, dq, ddq = biped_states(11, 5)
    tau_rabbit, _ = ReferenceBiped(PlanarBipedParams.rabbit()).inverse_dynamics_batch(q, dq, ddq)
    assert np.abs(robot.inverse_dynamics(q, dq, ddq).tau - tau_rabbit).max() > 1.0


@pytest.mark.parametrize("stance", STANCES)
def test_bolt_inverse_dynamics_reproduced_by_constrained_forward_dynamics(bolt, stance):
    """Feed u and tau_v to Pinocchio's contact KKT forward dynamics: same ddq, same grf."""
    q, dq, ddq = biped_states(21, 20, knee_sign=-1.0)
    out = bolt.inverse_dynamics(q, dq, ddq, stance)
    m = bolt.stance_map(stance)
    model, data = bolt.model, bolt.model.createData()
    torque_row = _ground_torque_row(bolt, stance)
    for i in range(len(q)):
        x, v, a = _pin_state(bolt, q[i], dq[i], ddq[i], stance)
        # tau = A^T tau_theta; tau_theta = motor torques + the ground torque tau_v on the tibia
        tau_theta = np.linalg.solve(m.A.T, out.tau[i])
        ground = out.tau_v[i] * torque_row
        assert tau_theta[0] == pytest.approx(ground[2], rel=1e-12, abs=1e-12)
        motors = tau_theta[1:] - ground[3:]
        tau_pin = np.concatenate((np.zeros(3), motors)) + ground
        J, drift = _foot_contact(bolt, x, v, stance)
        acc = pin.forwardDynamics(model, data, x, v, tau_pin, J, drift)
        scale = np.abs(a).max()
        np.testing.assert_allclose(acc, a, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(
            data.lambda_c, out.grf[i], rtol=0, atol=1e-9 * np.abs(out.grf[i]).max()
        )


@pytest.mark.parametrize("stance", STANCES)
def test_bolt_grf_and_tau_v_from_momentum_balance(bolt, stance):
    """dP/dt = grf + m g and dL_foot/dt = tau_v + (c - foot) x m g, from Pinocchio's COM and
    centroidal momentum rate."""
    q, dq, ddq = biped_states(22, 20, knee_sign=-1.0)
    out = bolt.inverse_dynamics(q, dq, ddq, stance)
    model, data = bolt.model, bolt.model.createData()
    mass, g = bolt.total_mass, np.array([0.0, -9.81])
    for i in range(len(q)):
        x, v, a = _pin_state(bolt, q[i], dq[i], ddq[i], stance)
        pin.centerOfMass(model, data, x, v, a)
        acom = data.acom[0][[0, 2]]
        np.testing.assert_allclose(out.grf[i], mass * (acom - g), rtol=1e-10, atol=1e-10)
        dh = pin.computeCentroidalMomentumTimeVariation(model, data, x, v, a)
        com = data.com[0][[0, 2]]
        foot = np.zeros(2)  # configuration() pins the stance foot at the origin
        r = com - foot
        # angular momentum rate about the (fixed) foot, y component, planar cross product
        dL = dh.angular[1] + (r[1] * mass * acom[0] - r[0] * mass * acom[1])
        gravity_moment = r[1] * mass * g[0] - r[0] * mass * g[1]
        assert out.tau_v[i] == pytest.approx(dL - gravity_moment, rel=1e-9, abs=1e-10)


def test_bolt_planar_rows_decouple_from_the_off_plane_ones(bolt):
    """RNEA on the 3D reduced model with a free-flyer root (not the planar base) gives the same
    x, z, pitch and joint rows: the y offsets and the products of inertia of Bolt's links only
    load the off-plane rows (y force, roll and yaw torque), which the planar base supplies."""
    path = str(bolt.urdf_path)
    full = pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())
    locked = [full.getJointId(j) for j in ("FL_HAA", "FR_HAA")]
    free = pin.buildReducedModel(full, locked, pin.neutral(full))
    data = free.createData()
    q, dq, ddq = biped_states(23, 10, knee_sign=-1.0)
    off_plane = 0.0
    for i in range(10):
        x, v, a = _pin_state(bolt, q[i], dq[i], ddq[i], "left")
        tau_planar = pin.rnea(bolt.model, bolt.model.createData(), x, v, a)
        # free flyer: (x, y, z, quaternion) with a pitch rotation about y; LOCAL velocities
        R = pin.utils.rotate("y", x[2])
        qf = np.concatenate(([x[0], 0.0, x[1]], pin.Quaternion(R).coeffs(), x[3:]))
        lin_v = R.T @ np.array([v[0], 0.0, v[1]])
        lin_a = R.T @ np.array([a[0], 0.0, a[1]]) - np.cross([0.0, v[2], 0.0], lin_v)
        vf = np.concatenate((lin_v, [0.0, v[2], 0.0], v[3:]))
        af = np.concatenate((lin_a, [0.0, a[2], 0.0], a[3:]))
        tau_free = pin.rnea(free, data, qf, vf, af)
        force = R @ tau_free[:3]  # base force, world frame
        np.testing.assert_allclose([force[0], force[2]], tau_planar[:2], atol=1e-10)
        np.testing.assert_allclose(tau_free[4], tau_planar[2], atol=1e-10)  # pitch
        np.testing.assert_allclose(tau_free[6:], tau_planar[3:], atol=1e-10)  # joints
        off_plane = max(off_plane, abs(force[1]), abs(tau_free[3]), abs(tau_free[5]))
    assert off_plane > 1e-3  # the off-plane rows are really loaded (they are not compared)


def _bolt_planar_params(urdf: Path) -> PlanarBipedParams:
    """Bolt's sagittal parameters read from the URDF XML (no Pinocchio): torso = base link +
    shoulders, whose direction is hip -> COM; I_yy about each COM with the x-z parallel axis."""
    root = etree.parse(str(urdf)).getroot()

    def inertial(link):
        el = root.find(f"link[@name='{link}']/inertial")
        c = np.array([float(v) for v in el.find("origin").get("xyz").split()])
        return float(el.find("mass").get("value")), c, float(el.find("inertia").get("iyy"))

    def origin(joint):
        return np.array(
            [float(v) for v in root.find(f"joint[@name='{joint}']/origin").get("xyz").split()]
        )

    parts = [inertial("base_link")]
    for side in ("FL", "FR"):
        m, c, i = inertial(f"{side}_SHOULDER")
        parts.append((m, c + origin(f"{side}_HAA"), i))
    mt = sum(p[0] for p in parts)
    ct = sum(p[0] * p[1] for p in parts) / mt
    It = sum(p[2] + p[0] * ((p[1][0] - ct[0]) ** 2 + (p[1][2] - ct[2]) ** 2) for p in parts)
    hip = origin("FL_HAA") + origin("FL_HFE")
    d_torso = math.hypot(ct[0] - hip[0], ct[2] - hip[2])
    mf, cf, If = inertial("FL_UPPER_LEG")
    ms, cs, Is = inertial("FL_LOWER_LEG")
    _, _, Ifoot = inertial("FL_FOOT")  # mass 0: only its rotational inertia adds
    return PlanarBipedParams(
        torso_mass=mt,
        torso_inertia=It,
        torso_length=d_torso,
        torso_com=d_torso,
        femur_mass=mf,
        femur_inertia=If,
        femur_length=-origin("FL_KFE")[2],
        femur_com=-cf[2],
        tibia_mass=ms,
        tibia_inertia=Is + Ifoot,
        tibia_length=-origin("FL_ANKLE")[2],
        tibia_com=-cs[2],
    )


def _bolt_copy_with_femur_com_on_axis(tmp_path: Path) -> Path:
    doc = etree.parse(str(bolt_urdf_path()))
    for side in ("FL", "FR"):
        o = doc.getroot().find(f"link[@name='{side}_UPPER_LEG']/inertial/origin")
        x, y, z = o.get("xyz").split()
        o.set("xyz", f"0 {y} {z}")
    share = bolt_urdf_path().parents[4]  # .../share, which holds example-robot-data/
    for mesh in doc.getroot().iter("mesh"):
        mesh.set("filename", str(share / mesh.get("filename").removeprefix("package://")))
    out = tmp_path / "bolt_femur_on_axis.urdf"
    doc.write(str(out))
    return out


def test_bolt_matches_independent_lagrangian_of_its_sagittal_parameters(tmp_path):
    """The sympy model with Bolt's x-z parameters (read from the XML). Bolt's femur COM is
    1.4e-5 m off the hip-knee line, which the five-link reference cannot represent: with it
    moved onto the line (a copy of the URDF) the agreement is to 1e-8; Bolt itself agrees to
    the size of that offset (4.3e-5 relative)."""
    ref = ReferenceBiped(_bolt_planar_params(bolt_urdf_path()))
    spec = rp.model.spec.builtin_spec("bolt")
    on_axis = rp.load_biped(
        _bolt_copy_with_femur_com_on_axis(tmp_path), legs=spec.legs, lock=spec.lock
    )
    assert_matches_reference(on_axis, ref, seed=31, tol=1e-8)
    assert_matches_reference(rp.load_biped("bolt"), ref, seed=31, tol=2e-4)


FIELDS = ("tau", "grf", "dtau_dq", "dtau_dv", "dtau_da", "dgrf_dq", "dgrf_dv", "dgrf_da")


def _biped(name, robot, bolt, lopsided):
    """The fixture called ``name``, of RABBIT, Bolt and RABBIT with legs that differ."""
    return {"rabbit": robot, "bolt": bolt, "lopsided": lopsided}[name]


@pytest.mark.parametrize("name", ["rabbit", "bolt", "lopsided"])
@pytest.mark.parametrize("stance", STANCES)
def test_one_sample_equals_the_batch(robot, bolt, lopsided, name, stance):
    """A single sample takes the fast path (one pin.rnea on the pinned model, issue #29) and a
    batch the batched one: the same numbers, with and without derivatives, for RABBIT, Bolt
    (knees backward, locked joints) and legs that differ."""
    biped = _biped(name, robot, bolt, lopsided)
    q, dq, ddq = biped_states(41, 6, knee_sign=biped.knee_direction)
    for derivatives in (False, True):
        batch = biped.inverse_dynamics(q, dq, ddq, stance, derivatives=derivatives)
        for i in range(len(q)):
            one = biped.inverse_dynamics(q[i], dq[i], ddq[i], stance, derivatives=derivatives)
            scale = max(1.0, np.abs(batch.tau[i]).max(), np.abs(batch.grf[i]).max())
            for field in FIELDS:
                a, b = getattr(one, field), getattr(batch, field)
                if not derivatives and field.startswith("d"):
                    assert a is None and b is None
                    continue
                assert a.shape == b.shape[1:]
                assert np.abs(a - b[i]).max() <= 1e-12 * scale, (field, i)


@pytest.mark.parametrize("name", ["rabbit", "bolt", "lopsided"])
@pytest.mark.parametrize("stance", STANCES)
def test_pinned_dynamics_equal_the_floating_base_route(robot, bolt, lopsided, name, stance):
    """The rooted pinned model against the robot's own floating-base model (RNEA at the
    foot-pinned Pinocchio state, mapped to paper coordinates): tau and grf, for RABBIT, Bolt
    and legs that differ, both stances."""
    biped = _biped(name, robot, bolt, lopsided)
    q, dq, ddq = biped_states(42, 5, knee_sign=biped.knee_direction)
    out = biped.inverse_dynamics(q, dq, ddq, stance)
    for i in range(len(q)):
        tau, grf = floating_inverse_dynamics(biped, q[i], dq[i], ddq[i], stance)
        scale = max(1.0, np.abs(tau).max(), np.abs(grf).max())
        assert np.abs(out.tau[i] - tau).max() <= 1e-7 * scale  # central differences in J_phi
        assert np.abs(out.grf[i] - grf).max() <= 1e-10 * scale


@pytest.mark.parametrize("name", ["bolt", "lopsided"])
@pytest.mark.parametrize("stance", STANCES)
def test_derivatives_of_bolt_and_of_legs_that_differ_against_finite_differences(
    robot, bolt, lopsided, name, stance
):
    """Every analytic derivative of (tau, grf) against central differences of the values, on
    the robots the RABBIT test above does not cover: Bolt's backward knees and locked joints,
    and legs that differ (the swing leg's model is not the stance leg's)."""
    biped = _biped(name, robot, bolt, lopsided)
    states = biped_states(43, 4, knee_sign=biped.knee_direction)
    _derivatives_against_finite_differences(biped, stance, *states)


def test_derivatives_against_the_sympy_model(robot, ref):
    """d (tau, grf) / d (q, dq, ddq) against central differences of the independent sympy
    model (no Pinocchio in it), left stance."""
    q, dq, ddq = random_states(44, 4)
    out = robot.inverse_dynamics(q, dq, ddq, "left", derivatives=True)
    for i in range(len(q)):
        args = [q[i], dq[i], ddq[i]]
        for k, var in enumerate(("q", "v", "a")):

            def f(x, k=k, args=args):
                a = list(args)
                a[k] = x
                return np.concatenate(ref.inverse_dynamics(*a))

            num = fd_jacobian(f, args[k])
            ana = np.concatenate((getattr(out, f"dtau_d{var}")[i], getattr(out, f"dgrf_d{var}")[i]))
            assert np.abs(num - ana).max() < 1e-6 * max(1.0, np.abs(num).max()), (var, i)


def test_results_survive_the_next_evaluation(robot):
    """The batched evaluation reuses its buffers: what it returned stays what it was after
    later calls of the same size and of larger and smaller ones (the buffers grow), and a
    call after growing equals a fresh robot's."""
    q, dq, ddq = random_states(45, 41)
    first = robot.inverse_dynamics(q, dq, ddq, derivatives=True)
    values = robot.inverse_dynamics(q, dq, ddq)
    kept = {f: np.array(getattr(first, f)) for f in FIELDS}
    kept_values = np.array(values.tau)
    other = random_states(47, 41)
    robot.inverse_dynamics(*other, derivatives=True)
    robot.inverse_dynamics(*other)
    for f, a in kept.items():
        np.testing.assert_array_equal(getattr(first, f), a)
    np.testing.assert_array_equal(values.tau, kept_values)
    big = random_states(46, 150)
    robot.inverse_dynamics(*big, derivatives=True)
    small = robot.inverse_dynamics(q[:7], dq[:7], ddq[:7], derivatives=True)
    for f, a in kept.items():
        np.testing.assert_array_equal(getattr(small, f), a[:7])
    fresh = rp.load_rabbit().inverse_dynamics(*big, derivatives=True)
    again = robot.inverse_dynamics(*big, derivatives=True)
    for f in FIELDS:
        np.testing.assert_array_equal(getattr(again, f), getattr(fresh, f))


def test_an_empty_trajectory_has_empty_dynamics(robot):
    """No samples in, no samples out (with derivatives too), on a fresh robot's first call."""
    fresh = rp.load_rabbit()
    empty = np.zeros((0, 5))
    out = fresh.inverse_dynamics(empty, empty, empty, derivatives=True)
    assert out.tau.shape == (0, 5) and out.grf.shape == (0, 2) and out.dgrf_da.shape == (0, 2, 5)
    assert fresh.inverse_dynamics(empty, empty, empty, "right").tau.shape == (0, 5)
    assert fresh.forward_dynamics(empty, empty, np.zeros((0, 4))).ddq.shape == (0, 5)
