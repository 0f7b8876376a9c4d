"""The single-sample pinned dynamics agree with the batch dynamics of rabbit_pin.model.dynamics."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.model.dynamics import mass_matrix
from rabbit_pin.model.pinned import PinnedStance


def _robots():
    out = [rp.load_rabbit()]
    try:
        out.append(rp.load_biped("bolt"))
    except rp.RabbitPinError:
        pass
    return out


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: r.name)
@pytest.mark.parametrize("stance", ["left", "right"])
def test_single_sample_dynamics_equal_the_batch_ones(robot, stance):
    p = PinnedStance(robot, stance)
    rng = np.random.default_rng(3)
    for _ in range(6):
        q, dq, ddq = rng.uniform(-1, 1, 5), rng.uniform(-3, 3, 5), rng.uniform(-5, 5, 5)
        u = rng.uniform(-20, 20, 4)
        M, H, G, g0 = p.terms(q, dq)
        ref = robot.inverse_dynamics(q, dq, ddq, stance)
        scale = max(1.0, np.abs(ref.tau).max(), np.abs(ref.grf).max())
        assert np.abs(M - mass_matrix(robot, q[None], stance)[0]).max() <= 1e-12 * scale
        assert np.abs(M @ ddq + H - ref.tau).max() <= 1e-12 * scale
        assert np.abs(G @ ddq + g0 - ref.grf).max() <= 1e-12 * scale
        tau, grf = p.inverse(q, dq, ddq)
        assert np.abs(tau - ref.tau).max() <= 1e-12 * scale
        assert np.abs(grf - ref.grf).max() <= 1e-12 * scale
        fd = robot.forward_dynamics(q, dq, u, stance)
        ddq2, grf2 = p.forward(q, dq, u)
        assert np.abs(ddq2 - fd.ddq).max() <= 1e-9 * max(1.0, np.abs(fd.ddq).max())
        assert np.abs(grf2 - fd.grf).max() <= 1e-9 * max(1.0, np.abs(fd.grf).max())
