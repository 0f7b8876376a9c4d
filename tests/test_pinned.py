"""The single-sample pinned dynamics (the foot-rooted Pinocchio models) agree with the robot's
own floating-base model and with the independent sympy model."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import floating_inverse_dynamics, floating_mass_matrix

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
def test_single_sample_dynamics_equal_the_floating_base_ones(robot, stance):
    """M, H, G, g0, the inverse and the forward dynamics of the pinned models against the
    robot's own floating-base model mapped to paper coordinates (tests/helpers.py: RNEA and
    CRBA at the foot-pinned Pinocchio state, J_phi by central differences)."""
    p = PinnedStance(robot, stance)
    for q, dq, ddq, u, tau_v in _states(np.random.default_rng(3)):
        M, H, G, g0 = p.terms(q, dq)
        tau_f, grf_f = floating_inverse_dynamics(robot, q, dq, ddq, stance)
        bias, g_bias = floating_inverse_dynamics(robot, q, dq, np.zeros(5), stance)
        M_f = floating_mass_matrix(robot, q, stance)
        scale = max(1.0, np.abs(tau_f).max(), np.abs(grf_f).max())
        assert np.abs(M - M_f).max() <= 1e-7 * np.abs(M_f).max()
        assert np.abs(H - bias).max() <= 1e-7 * max(1.0, np.abs(bias).max())
        assert np.abs(M @ ddq + H - tau_f).max() <= 1e-7 * scale
        assert np.abs(G @ ddq + g0 - grf_f).max() <= 1e-7 * scale
        tau, grf = p.inverse(q, dq, ddq)
        assert np.abs(tau - tau_f).max() <= 1e-7 * scale
        assert np.abs(grf - grf_f).max() <= 1e-10 * scale
        ddq_f = np.linalg.solve(M_f, np.concatenate(([tau_v], u)) - bias)
        ddq2, grf2 = p.forward(q, dq, u, tau_v)
        assert np.abs(ddq2 - ddq_f).max() <= 1e-6 * max(1.0, np.abs(ddq_f).max())
        _, grf_at = floating_inverse_dynamics(robot, q, dq, ddq2, stance)
        assert np.abs(grf2 - grf_at).max() <= 1e-10 * max(1.0, np.abs(grf_at).max())
        assert np.abs(p.accelerations(q, dq, u, tau_v) - ddq2).max() <= 1e-12 * max(
            1.0, np.abs(ddq2).max()
        )
        # the module functions are these models (one sample and batches alike)
        fd = robot.forward_dynamics(q, dq, u, stance, tau_v=tau_v)
        assert np.abs(fd.ddq - ddq2).max() <= 1e-12 * max(1.0, np.abs(ddq2).max())
        assert np.abs(mass_matrix(robot, q[None], stance)[0] - M).max() <= 1e-12 * np.abs(M).max()
        assert np.abs(g_bias - g0).max() <= 1e-10 * max(1.0, np.abs(g0).max())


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
