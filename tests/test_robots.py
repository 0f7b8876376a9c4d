"""Other robots through the same code path: Bolt (example-robot-data), a third five-link walker,
user specs and their errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from five_link_urdf import HZD_WALKER, write_five_link_urdf
from lxml import etree
from reference_model import PlanarBipedParams, ReferenceBiped

import rabbit_pin as rp
from rabbit_pin import errors
from rabbit_pin.cli import main
from rabbit_pin.model.spec import bolt_urdf_path
from rabbit_pin.problem import limits_for, stair_problem

STANCES = ("left", "right")


@pytest.fixture(scope="module")
def bolt() -> rp.Biped:
    return rp.load_biped("bolt")


@pytest.fixture(scope="module")
def walker_urdf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_five_link_urdf(tmp_path_factory.mktemp("walker") / "hzd_walker.urdf")


def random_states(seed: int, n: int, knee_sign: float = 1.0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.0, 1.0, (n, 5))
    q[:, 1] = knee_sign * rng.uniform(0.0, 2.0, n)
    q[:, 4] = knee_sign * rng.uniform(0.0, 2.0, n)
    return q, rng.normal(0.0, 3.0, (n, 5)), rng.normal(0.0, 20.0, (n, 5))


def assert_matches_reference(robot: rp.Biped, ref: ReferenceBiped, seed: int, tol: float):
    q, dq, ddq = random_states(seed, 40)
    tau_ref, grf_ref = ref.inverse_dynamics_batch(q, dq, ddq)
    for stance in STANCES:
        out = robot.inverse_dynamics(q, dq, ddq, stance)
        scale = np.abs(tau_ref).max(axis=1, keepdims=True)
        np.testing.assert_array_less(np.abs(out.tau - tau_ref) / scale, tol)
        np.testing.assert_array_less(
            np.abs(out.grf - grf_ref) / np.abs(grf_ref).max(axis=1, keepdims=True), tol
        )


# ---------------------------------------------------------------------- third robot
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
    q, dq, ddq = random_states(11, 5)
    tau_rabbit, _ = ReferenceBiped(PlanarBipedParams.rabbit()).inverse_dynamics_batch(q, dq, ddq)
    assert np.abs(robot.inverse_dynamics(q, dq, ddq).tau - tau_rabbit).max() > 1.0


def test_five_link_walker_boundary_configurations_reach_the_treads(walker_urdf):
    robot = rp.load_biped(walker_urdf)
    problem = stair_problem(robot, rise=0.15, tread=0.4, limits=limits_for(robot))
    start = robot.points(np.array(problem.q_start))["swing_foot"]
    end = robot.points(np.array(problem.q_end))["swing_foot"]
    np.testing.assert_allclose(start, [-0.4, -0.15], atol=1e-12)
    np.testing.assert_allclose(end, [0.4, 0.15], atol=1e-12)
    assert problem.limits.torque == 150.0 and problem.limits.speed == 10.0  # from its URDF


# ---------------------------------------------------------------------- Bolt: the model
def test_bolt_is_found_through_the_installed_distribution():
    path = bolt_urdf_path()
    assert path.is_file() and path.name == "bolt.urdf"
    assert "example-robot-data" in str(path)


def test_bolt_reduced_to_the_sagittal_plane(bolt):
    assert bolt.name == "bolt"
    assert bolt.lock == {"FL_HAA": 0.0, "FR_HAA": 0.0}
    assert [bolt.model.names[j] for j in range(1, bolt.model.njoints)] == [
        "base_x",
        "base_z",
        "base_pitch",
        "FL_HFE",
        "FL_KFE",
        "FR_HFE",
        "FR_KFE",
    ]
    for leg in bolt.legs.values():
        assert leg.hip_axis == 1.0 and leg.knee_axis == 1.0  # +y after locking HAA at 0
        assert leg.femur_length == pytest.approx(0.2, abs=1e-12)  # x-z distance; y ignored
        assert leg.tibia_length == pytest.approx(0.2, abs=1e-12)
    # every mass of the URDF is in the reduced model (shoulders merged into the torso)
    root = etree.parse(str(bolt.urdf_path)).getroot()
    masses = [float(m.get("value")) for m in root.iter("mass")]
    assert bolt.total_mass == pytest.approx(sum(masses), rel=1e-12)
    assert {j: (lim.effort, lim.velocity) for j, lim in bolt.joint_limits.items()} == {
        j: (1000.0, 1000.0) for j in ("FL_HFE", "FL_KFE", "FR_HFE", "FR_KFE")
    }


def test_bolt_limits_come_from_its_urdf(bolt):
    lim = limits_for(bolt)
    assert (lim.torque, lim.speed) == (1000.0, 1000.0)
    assert (lim.normal_force, lim.tau_v) == (0.3, 0.01)  # the built-in spec's defaults
    assert lim.knee == (-2.6, 0.0)  # knees bent backward, as on the robot
    assert limits_for(bolt, torque=2.0).torque == 2.0


def test_bolt_boundary_configurations_bend_its_knees_backward(bolt):
    problem = stair_problem(bolt, rise=0.05, tread=0.10, limits=limits_for(bolt))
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
    assert stair_problem(fwd, rise=0.05, tread=0.10).q_start[1] > 0.5


def test_bolt_paper_coordinates_put_the_feet_where_pinocchio_does(bolt):
    q, _, _ = random_states(5, 10)
    data = bolt.model.createData()
    for stance in STANCES:
        for i in range(10):
            x = bolt.configuration(q[i], stance, foot=(0.3, -0.1))
            pin.framesForwardKinematics(bolt.model, data, x)
            pts = bolt.points(q[i], stance)
            for leg, role in ((stance, "stance_foot"), (rp.model.other_leg(stance), "swing_foot")):
                t = data.oMf[bolt.model.getFrameId(bolt.legs[leg].foot_frame)].translation
                np.testing.assert_allclose([t[0], t[2]], pts[role] + [0.3, -0.1], atol=1e-12)


def _pin_state(robot: rp.Biped, q, dq, ddq, stance):
    return (
        robot.configuration(q, stance),
        robot.velocity(q, dq, stance),
        robot.acceleration(q, dq, ddq, stance),
    )


def _foot_contact(robot: rp.Biped, x, v, stance):
    """x-z rows of the stance foot's Jacobian and drift, from Pinocchio alone."""
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(robot.legs[stance].foot_frame)
    pin.computeJointJacobians(model, data, x)
    pin.forwardKinematics(model, data, x, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    J = pin.getFrameJacobian(model, data, fid, rf)[[0, 2]]
    drift = pin.getFrameClassicalAcceleration(model, data, fid, rf).linear[[0, 2]]
    return J, drift


def _ground_torque_row(robot: rp.Biped, stance: str) -> np.ndarray:
    """Generalized force of a unit ground torque about +y on the stance tibia."""
    model = robot.model
    row = np.zeros(model.nv)
    jid = model.getJointId(robot.legs[stance].knee_joint)
    fid = model.getFrameId(robot.legs[stance].foot_frame)
    data = model.createData()
    pin.computeJointJacobians(model, data, pin.neutral(model))
    pin.updateFramePlacements(model, data)
    row[:] = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.WORLD)[4]
    assert model.frames[fid].parentJoint == jid
    return row


@pytest.mark.parametrize("stance", STANCES)
def test_bolt_inverse_dynamics_reproduced_by_constrained_forward_dynamics(bolt, stance):
    """Feed u and tau_v to Pinocchio's contact KKT forward dynamics: same ddq, same grf."""
    q, dq, ddq = random_states(21, 20, knee_sign=-1.0)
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
    q, dq, ddq = random_states(22, 20, knee_sign=-1.0)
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
    q, dq, ddq = random_states(23, 10, knee_sign=-1.0)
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


# ---------------------------------------------------------------------- specs and errors
def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


BOLT_SPEC = """
[legs.left]
hip = "FL_HFE"
knee = "FL_KFE"
foot = "FL_FOOT"
[legs.right]
hip = "FR_HFE"
knee = "FR_KFE"
foot = "FR_FOOT"
[lock]
FL_HAA = 0.0
FR_HAA = 0.0
[limits]
normal_force = 0.5
"""


def test_spec_file_loads_bolt_from_its_urdf(tmp_path):
    spec = _write(tmp_path / "bolt.toml", f'urdf = "{bolt_urdf_path()}"\n' + BOLT_SPEC)
    robot = rp.load_biped(spec)
    assert robot.legs["right"].knee_joint == "FR_KFE"
    assert robot.limit_defaults == {"normal_force": 0.5}
    same = rp.load_biped(bolt_urdf_path(), spec=spec)  # --robot URDF --spec FILE
    assert same.model.nv == robot.model.nv == 7


def _spec_error(tmp_path, text, error, *fragments, source=None):
    spec = _write(tmp_path / "spec.toml", text)
    with pytest.raises(error) as info:
        rp.limits_for(rp.load_biped(source or "bolt", spec=spec))
    for f in fragments:
        assert f in str(info.value), str(info.value)
    return str(info.value)


def test_spec_missing_joint_lists_the_candidates(tmp_path):
    msg = _spec_error(
        tmp_path,
        BOLT_SPEC.replace('"FL_KFE"', '"FL_KNEE"'),
        errors.LegStructureError,
        "'FL_KNEE'",
        "left knee joint",
        "candidates",
        "FL_KFE",
    )
    assert str(bolt_urdf_path()) in msg


def test_spec_missing_foot_frame_lists_the_candidates(tmp_path):
    _spec_error(
        tmp_path,
        BOLT_SPEC.replace('"FR_FOOT"', '"FR_TOE"'),
        errors.LegStructureError,
        "'FR_TOE'",
        "candidates",
        "FR_FOOT",
    )


def test_spec_lock_unknown_joint_lists_the_candidates(tmp_path):
    _spec_error(
        tmp_path,
        BOLT_SPEC.replace("FL_HAA = 0.0", "FL_HAB = 0.0"),
        errors.LegStructureError,
        "'FL_HAB'",
        "candidates",
        "FL_HAA",
    )


def test_spec_lock_outside_the_joint_range(tmp_path):
    _spec_error(
        tmp_path,
        BOLT_SPEC.replace("FL_HAA = 0.0", "FL_HAA = 12.0"),
        errors.JointLimitError,
        "'FL_HAA'",
        "12.0",
        "[-10.0, 10.0]",
    )


def test_bolt_unlocked_abduction_is_an_axis_out_of_the_plane(tmp_path):
    text = BOLT_SPEC.split("[lock]")[0]
    _spec_error(
        tmp_path,
        text,
        errors.JointAxisError,
        "FL_HAA",
        "xyz='1 0 0'",
        "+y or -y",
        source=bolt_urdf_path(),
    )


def test_spec_leg_with_three_joints(tmp_path, walker_urdf):
    # a pelvis joint about y between the torso and the left hip: hip, knee and one more
    doc = etree.parse(str(walker_urdf))
    root = doc.getroot()
    pelvis = etree.SubElement(root, "link", name="pelvis_l")
    pelvis.append(
        etree.fromstring(
            '<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" '
            'izz="0.01"/></inertial>'
        )
    )
    hip = root.find("joint[@name='jl1']")
    hip.find("parent").set("link", "pelvis_l")
    root.append(
        etree.fromstring(
            '<joint name="jl0" type="revolute"><parent link="body"/><child link="pelvis_l"/>'
            '<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="10"/></joint>'
        )
    )
    path = tmp_path / "three.urdf"
    doc.write(str(path))
    text = (
        '[legs.left]\nhip = "jl1"\nknee = "jl2"\nfoot = "toe_l"\n'
        '[legs.right]\nhip = "jr1"\nknee = "jr2"\nfoot = "toe_r"\n'
    )
    _spec_error(
        tmp_path, text, errors.LegStructureError, "'jl0'", "'jl1'", "three joints", source=path
    )
    with pytest.raises(errors.LegStructureError, match="more than two joints"):
        rp.load_biped(path)  # automatic detection says the same
    robot = rp.load_biped(path, lock={"jl0": 0.0})  # locking it gives a five-link biped again
    assert robot.total_mass == pytest.approx(33.0)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("legs = 3\n", "[legs]"),
        ('[legs.left]\nhip = "FL_HFE"\n[legs.right]\n', "[legs.left]"),
        ("[lock]\nFL_HAA = 'zero'\n", "[lock] FL_HAA"),
        ("[limits]\ntorq = 2\n", "unknown keys ['torq']"),
        ("robot = 'bolt'\n", "unknown keys ['robot']"),
        ("knee = 'sideways'\n", "expected one of ('forward', 'backward')"),
        ("[lock\n", "not valid TOML"),
    ],
)
def test_malformed_spec(tmp_path, text, fragment):
    _spec_error(tmp_path, text, errors.RobotSpecError, fragment, "spec.toml")


def test_unknown_builtin_or_missing_spec(tmp_path):
    with pytest.raises(errors.URDFNotFoundError, match="nosuch"):
        rp.load_biped("nosuch")
    with pytest.raises(errors.RobotSpecError, match="no such file"):
        rp.load_biped(tmp_path / "nosuch.toml")


def test_cli_info_bolt(capfd):
    assert main(["info", "--robot", "bolt"]) == 0
    out, err = capfd.readouterr()
    assert "FL_HFE" in out and "FR_FOOT" in out and "total 1.254 kg" in out and err == ""


def test_cli_bad_spec_is_one_line(tmp_path, capfd):
    spec = _write(tmp_path / "bad.toml", BOLT_SPEC.replace('"FL_KFE"', '"FL_KNEE"'))
    code = main(["climb", "--robot", "bolt", "--spec", str(spec), "--output", str(tmp_path)])
    out, err = capfd.readouterr()
    assert code == 1
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("rabbit-pin climb: error:"), err
    assert "FL_KNEE" in lines[0] and "candidates" in lines[0]


def test_bolt_visuals_are_its_stl_meshes(bolt):
    import meshcat.geometry as mg

    meshes = [g.meshPath for g in bolt.visual_model.geometryObjects]
    assert len(meshes) == 9 and all(m.endswith(".stl") and Path(m).is_file() for m in meshes)
    # the viewer hands these files to Meshcat: each must parse as an STL mesh
    for m in set(meshes):
        assert len(mg.StlMeshGeometry.from_file(m).contents.data) > 1000


# ---------------------------------------------------------------------- solves
def _check_solution(robot: rp.Biped, out: Path):
    """Replay the saved u and tau_v through Pinocchio's constrained forward dynamics (not the
    optimizer's inverse dynamics): the saved accelerations and a pressed foot come back; the
    saved torques, tau_v and clearance keep their limits."""
    d = json.loads((out / "solution.json").read_text())
    assert d["success"], d["message"]
    q, dq, ddq, u, tau_v = (np.array(d[k]) for k in ("q", "dq", "ddq", "u", "tau_v"))
    stance = d["problem"]["stance"]
    m = robot.stance_map(stance)
    model, data = robot.model, robot.model.createData()
    lim = d["problem"]["limits"]
    torque_row = _ground_torque_row(robot, stance)
    for i in range(0, len(q), 10):
        x, v, a = _pin_state(robot, q[i], dq[i], ddq[i], stance)
        tau_theta = np.linalg.solve(m.A.T, np.concatenate(([tau_v[i]], u[i])))
        ground = tau_v[i] * torque_row
        tau_pin = np.concatenate((np.zeros(3), tau_theta[1:] - ground[3:])) + ground
        J, drift = _foot_contact(robot, x, v, stance)
        acc = pin.forwardDynamics(model, data, x, v, tau_pin, J, drift)
        np.testing.assert_allclose(acc, a, rtol=0, atol=1e-8 * max(1.0, np.abs(a).max()))
        assert data.lambda_c[1] >= lim["normal_force"] - 1e-6
        assert abs(data.lambda_c[0]) <= lim["mu"] * data.lambda_c[1] + 1e-6
    assert np.abs(u).max() <= lim["torque"] + 1e-6
    assert np.abs(tau_v).max() <= lim["tau_v"] + 1e-6
    assert d["metrics"]["min_clearance"] >= lim["clearance"] - 1e-6
    return d


@pytest.mark.slow
def test_bolt_climb_cli(tmp_path, bolt):
    out = tmp_path / "bolt"
    code = main(
        [
            "climb", "--robot", "bolt", "--rise", "0.05", "--tread", "0.10",
            "--knee-bend", "0.1", "--output", str(out), "--no-figures", "--quiet",
        ]
    )  # fmt: skip
    assert code == 0
    d = _check_solution(bolt, out)
    assert d["robot"] == "bolt" and d["problem"]["stairs"] == {"tread": 0.1, "rise": 0.05}
    assert np.all(np.array(d["q"])[:, [1, 4]] <= 1e-9)  # knees bent backward throughout


@pytest.mark.slow
def test_five_link_walker_climb(tmp_path, walker_urdf):  # 59 iterations, 32 s on 2 shared cores
    out = tmp_path / "walker"
    code = main(
        [
            "climb", "--robot", str(walker_urdf), "--rise", "0.1", "--tread", "0.4",
            "--knee-bend", "0.1", "--output", str(out), "--no-figures", "--quiet",
        ]
    )  # fmt: skip
    assert code == 0
    robot = rp.load_biped(walker_urdf)
    d = _check_solution(robot, out)
    # the saved motion through the independent model: tau_v within its bound, same u
    ref = ReferenceBiped(HZD_WALKER)
    q, dq, ddq, u = (np.array(d[k]) for k in ("q", "dq", "ddq", "u"))
    tau_ref, _ = ref.inverse_dynamics_batch(q, dq, ddq)
    np.testing.assert_allclose(tau_ref[:, 1:], u, atol=1e-6 * np.abs(u).max())
    assert np.abs(tau_ref[:, 0]).max() <= d["problem"]["limits"]["tau_v"] * (1 + 1e-3)
