"""Plain helpers shared by several test files: Table 2's postures, seeded random states,
finite differences and Pinocchio-only contact terms (fixtures are in ``conftest.py``)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from reference_model import ReferenceBiped

import rabbit_pin as rp
from rabbit_pin.cli import EXIT_BAD_INPUT, EXIT_FAILED, main

STANCES = ("left", "right")

#: A run that fails fast: one start through trust-constr's rounds, one iteration (the default
#: multi-start would solve the level walk).
FAST_FAILURE = ["walk", "--maxiter", "1", "--starts", "1", "--no-sqp-first", "--quiet"]
#: The same without figures: what the CLI tests run.
FAST = [*FAST_FAILURE, "--no-figures"]


def failed_walk(folder):
    """``folder`` after the CLI's fast failing walk of RABBIT (:data:`FAST`) into it: a run
    folder with its (failed) solution.json."""
    assert main([*FAST, "-o", str(folder)]) == EXIT_FAILED
    return folder


def refused(capsys, argv: list[str], *words: str) -> str:
    """``main(argv)`` exits 1 with one 'error:' line naming ``words``."""
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and ": error: " in lines[0], err
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


Q_START = np.array([0.2618, 1.3140, -1.2267, -0.0219, 0.0])


Q_END = np.array([0.1964, 0.0, 0.0219, 1.2267, 1.3140])


def random_states(seed: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.2, 1.2, (n, 5))
    q[:, 1] = rng.uniform(0.0, 2.0, n)  # knees bent the human way
    q[:, 4] = rng.uniform(0.0, 2.0, n)
    return q, rng.normal(0.0, 3.0, (n, 5)), rng.normal(0.0, 20.0, (n, 5))


def biped_states(seed: int, n: int, knee_sign: float = 1.0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.0, 1.0, (n, 5))
    q[:, 1] = knee_sign * rng.uniform(0.0, 2.0, n)
    q[:, 4] = knee_sign * rng.uniform(0.0, 2.0, n)
    return q, rng.normal(0.0, 3.0, (n, 5)), rng.normal(0.0, 20.0, (n, 5))


def frame_xz(robot, x, name):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, x)
    t = data.oMf[robot.model.getFrameId(name)].translation
    return np.array([t[0], t[2]])


def fd_jacobian(f, x, h=1e-6):
    cols = [(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))]
    return np.stack(cols, axis=-1)


def fd(f, z, h=1e-6):
    return np.stack([(f(z + h * e) - f(z - h * e)) / (2 * h) for e in np.eye(len(z))], -1)


def assert_matches_reference(robot: rp.Biped, ref: ReferenceBiped, seed: int, tol: float):
    q, dq, ddq = biped_states(seed, 40)
    tau_ref, grf_ref = ref.inverse_dynamics_batch(q, dq, ddq)
    for stance in STANCES:
        out = robot.inverse_dynamics(q, dq, ddq, stance)
        scale = np.abs(tau_ref).max(axis=1, keepdims=True)
        np.testing.assert_array_less(np.abs(out.tau - tau_ref) / scale, tol)
        np.testing.assert_array_less(
            np.abs(out.grf - grf_ref) / np.abs(grf_ref).max(axis=1, keepdims=True), tol
        )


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


#: Bolt's legs and locked abduction joints as a spec file (test_model_spec, test_cli).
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


def rest_samples(q: np.ndarray, t: np.ndarray | None = None, duration: float = 1.0):
    """Samples of configurations q (N, 5) at rest, every one strictly inside the step, with
    the decision x = q (d/dx = d/dq); times ``t`` (default evenly spaced in (0, duration))."""
    from rabbit_pin.motion import Samples

    n = len(q)
    t = np.linspace(0.01, 0.99, n) * duration if t is None else np.asarray(t, float)
    eye = np.broadcast_to(np.eye(5), (n, 5, 5)).copy()
    zero = np.zeros_like(q)
    return Samples(
        t, t, q, zero, zero, duration, np.ones(n, bool), eye, 0 * eye, 0 * eye, None, None
    )


def outside_box_distance(p: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Distance of points (M, 2) to the nearest of boxes (K, 3) of (x_min, x_max, z_top),
    solid below the top (0 inside one)."""
    dx = np.maximum(np.maximum(box[:, 0] - p[:, :1], p[:, :1] - box[:, 1]), 0.0)
    dz = np.maximum(p[:, 1:] - box[:, 2], 0.0)
    return np.hypot(dx, dz).min(axis=1)


def right_stance_step(biped: rp.Biped, stairs: rp.Stairs | None = None) -> rp.ClimbProblem:
    """A right-stance climb that fits a robot whose legs differ: boundary_configurations'
    right-stance start, and as its end the next (left-stance) step's start relabeled (the
    start relabeled, the usual end, fits only legs that are alike)."""
    from rabbit_pin.postures import boundary_configurations

    stairs = rp.Stairs() if stairs is None else stairs
    q0, _ = boundary_configurations(biped, stairs, stance="right")
    q_next, _ = boundary_configurations(biped, stairs, stance="left")
    q1 = tuple(biped.relabel(np.array(q_next), "left"))
    return rp.ClimbProblem(stairs=stairs, stance="right", q_start=q0, q_end=q1, periodic=False)


def floating_inverse_dynamics(robot: rp.Biped, q, dq, ddq, stance):
    """(tau (5,), grf (2,)) of one sample through the robot's own floating-base model, not the
    pinned ones: RNEA at the Pinocchio state with the stance foot at rest gives the base
    force (grf, the base x and z joints being world translations) and the joint torques, and
    tau = J_phi^T tau_pin with J_phi = d q_pin / d q (the base block by central differences of
    the foot-pinned configuration, the angle block the stance map's A)."""
    x, v, a = _pin_state(robot, q, dq, ddq, stance)
    tau_pin = pin.rnea(robot.model, robot.model.createData(), x, v, a)
    jphi = _configuration_jacobian(robot, q, stance)
    return jphi.T @ tau_pin, tau_pin[:2]


def floating_mass_matrix(robot: rp.Biped, q, stance) -> np.ndarray:
    """J_phi^T M J_phi (5, 5): the pinned robot's mass matrix from the floating-base model's
    (see :func:`floating_inverse_dynamics`)."""
    M = pin.crba(robot.model, robot.model.createData(), robot.configuration(q, stance))
    M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle (before Pinocchio 4.1)
    jphi = _configuration_jacobian(robot, q, stance)
    return jphi.T @ M @ jphi


def _configuration_jacobian(robot: rp.Biped, q, stance) -> np.ndarray:
    """d q_pin / d q (nq, 5) with the stance foot pinned, by central differences."""
    return fd_jacobian(lambda z: robot.configuration(z, stance), np.asarray(q, float), 1e-6)
