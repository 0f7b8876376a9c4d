"""The single-sample pinned dynamics (the foot-rooted Pinocchio models) agree with the batch
dynamics of rabbit_pin.model.dynamics and with the independent sympy model."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import rabbit_pin as rp
from rabbit_pin.model.dynamics import mass_matrix
from rabbit_pin.model.pinned import PinnedStance, pinned_models


def _robots():
    out = [rp.load_rabbit()]
    try:
        out.append(rp.load_biped("bolt"))
    except rp.RabbitPinError:
        pass
    return out


def _states(rng, n=6):
    for _ in range(n):
        q, dq, ddq = rng.uniform(-1, 1, 5), rng.uniform(-3, 3, 5), rng.uniform(-5, 5, 5)
        yield q, dq, ddq, rng.uniform(-20, 20, 4), float(rng.uniform(-5, 5))


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: r.name)
@pytest.mark.parametrize("stance", ["left", "right"])
def test_single_sample_dynamics_equal_the_batch_ones(robot, stance):
    p = PinnedStance(robot, stance)
    for q, dq, ddq, u, tau_v in _states(np.random.default_rng(3)):
        M, H, G, g0 = p.terms(q, dq)
        ref = robot.inverse_dynamics(q, dq, ddq, stance)
        scale = max(1.0, np.abs(ref.tau).max(), np.abs(ref.grf).max())
        assert np.abs(M - mass_matrix(robot, q[None], stance)[0]).max() <= 1e-12 * scale
        assert np.abs(M @ ddq + H - ref.tau).max() <= 1e-12 * scale
        assert np.abs(G @ ddq + g0 - ref.grf).max() <= 1e-12 * scale
        tau, grf = p.inverse(q, dq, ddq)
        assert np.abs(tau - ref.tau).max() <= 1e-12 * scale
        assert np.abs(grf - ref.grf).max() <= 1e-12 * scale
        fd = robot.forward_dynamics(q, dq, u, stance, tau_v=tau_v)
        ddq2, grf2 = p.forward(q, dq, u, tau_v)
        assert np.abs(ddq2 - fd.ddq).max() <= 1e-10 * max(1.0, np.abs(fd.ddq).max())
        assert np.abs(grf2 - fd.grf).max() <= 1e-10 * max(1.0, np.abs(fd.grf).max())
        assert np.abs(p.accelerations(q, dq, u, tau_v) - fd.ddq).max() <= 1e-10 * max(
            1.0, np.abs(fd.ddq).max()
        )


def test_single_sample_dynamics_equal_the_sympy_model(ref):
    """RABBIT, left stance, against the tests' Lagrangian model (no Pinocchio in it)."""
    p = PinnedStance(rp.load_rabbit(), "left")
    for q, dq, ddq, u, tau_v in _states(np.random.default_rng(5)):
        tau_ref, grf_ref = ref.inverse_dynamics(q, dq, ddq)
        tau, grf = p.inverse(q, dq, ddq)
        assert np.abs(tau - tau_ref).max() <= 1e-10 * max(1.0, np.abs(tau_ref).max())
        assert np.abs(grf - grf_ref).max() <= 1e-10 * max(1.0, np.abs(grf_ref).max())
        dd_ref = ref.forward_dynamics(q, dq, np.concatenate(([tau_v], u)))
        dd, grf = p.forward(q, dq, u, tau_v)
        assert np.abs(dd - dd_ref).max() <= 1e-10 * max(1.0, np.abs(dd_ref).max())
        g_ref = ref.grf(q, dq, dd_ref)
        assert np.abs(grf - g_ref).max() <= 1e-10 * max(1.0, np.abs(g_ref).max())


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: r.name)
@pytest.mark.parametrize("stance", ["left", "right"])
def test_rooted_models_place_the_bodies_where_the_robot_does(robot, stance):
    """Joint vector = paper q: the chain's joints sit at the robot's foot, knees and hips."""
    fixed, _ = pinned_models(robot, stance)
    data = fixed.createData()
    names = ("stance_foot", "stance_knee", "stance_hip", "swing_hip", "swing_knee")
    for q, *_ in _states(np.random.default_rng(7), 4):
        pin.forwardKinematics(fixed, data, q)
        pts = robot.points(q, stance)
        for k, name in enumerate(names):
            xz = data.oMi[k + 1].translation[[0, 2]]
            assert np.abs(xz - pts[name]).max() <= 1e-12
        assert abs(pin.computeTotalMass(fixed) - pin.computeTotalMass(robot.model)) <= 1e-12
