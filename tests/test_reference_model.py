"""Self-checks of the independent sympy reference model (``tests/reference_model.py``)."""

from __future__ import annotations

import numpy as np
import pytest
from reference_model import (
    POINT_NAMES,
    RABBIT,
    PlanarBipedParams,
    ReferenceBiped,
    reference_biped,
    relabel,
    segment_angles,
)

Q_INITIAL = np.array([0.2618, 1.3140, -1.2267, -0.0219, 0.0])  # paper's Table 2
Q_FINAL = np.array([0.1964, 0.0, 0.0219, 1.2267, 1.3140])
GRAVITY_VEC = np.array([0.0, -RABBIT.gravity])


@pytest.fixture(scope="module")
def biped() -> ReferenceBiped:
    return reference_biped(RABBIT)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240521)


def _trajectory(seed: int, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth q(t) = q0 + sum of sines (seeded), with exact dq and ddq; arrays (N, 5)."""
    rng = np.random.default_rng(seed)
    q0 = 0.5 * (Q_INITIAL + Q_FINAL)
    amp = rng.uniform(0.1, 0.5, size=(3, 5))
    freq = rng.uniform(1.0, 6.0, size=(3, 5))
    phase = rng.uniform(0.0, 2 * np.pi, size=(3, 5))
    arg = freq[None] * t[:, None, None] + phase[None]
    q = q0 + np.sum(amp * np.sin(arg), axis=1)
    dq = np.sum(amp * freq * np.cos(arg), axis=1)
    ddq = -np.sum(amp * freq**2 * np.sin(arg), axis=1)
    return q, dq, ddq


def test_params() -> None:
    assert PlanarBipedParams.RABBIT is RABBIT
    assert RABBIT.total_mass == pytest.approx(40.0)
    assert reference_biped(RABBIT) is reference_biped(PlanarBipedParams.rabbit())


def test_statics(biped: ReferenceBiped, rng: np.random.Generator) -> None:
    """At rest: grf = (0, m g); tau_v = -m g x_com (sign of a torque about +y)."""
    m, g = RABBIT.total_mass, RABBIT.gravity
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, size=5)
        tau, grf = biped.inverse_dynamics(q, np.zeros(5), np.zeros(5))
        np.testing.assert_allclose(grf, [0.0, m * g], atol=1e-9)
        np.testing.assert_allclose(tau, biped.gravity(q), atol=1e-9)
        # Moment balance about the foot: tau_v + (r_com x m g_vec)_y = 0, and
        # (r x F)_y = r_z F_x - r_x F_z = r_x m g.
        x_com = biped.com(q)[0]
        assert tau[0] == pytest.approx(-m * g * x_com, abs=1e-9)
    # A robot leaning forward (COM ahead of the foot) needs a negative (backward) ground torque.
    q_lean = np.array([0.3, 0.0, 0.0, 0.0, 0.0])
    assert biped.com(q_lean)[0] > 0
    assert biped.inverse_dynamics(q_lean, np.zeros(5), np.zeros(5))[0][0] < 0


def test_mass_matrix(biped: ReferenceBiped, rng: np.random.Generator) -> None:
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, size=5)
        dq = rng.normal(size=5)
        mass = biped.mass_matrix(q)
        np.testing.assert_allclose(mass, mass.T, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(mass) > 0)
        kinetic, _ = biped.energy(q, dq)
        assert kinetic == pytest.approx(0.5 * dq @ mass @ dq, rel=1e-12)
        q7 = np.concatenate([rng.normal(size=2), q])
        mass7 = biped.mass_matrix7(q7)
        np.testing.assert_allclose(mass7[2:, 2:], mass, atol=1e-12)
        np.testing.assert_allclose(mass7[:2, :2], RABBIT.total_mass * np.eye(2), atol=1e-12)
        tau = rng.normal(size=5)
        ddq = biped.forward_dynamics(q, dq, tau)
        np.testing.assert_allclose(biped.inverse_dynamics(q, dq, ddq)[0], tau, atol=1e-9)


def test_power_balance(biped: ReferenceBiped) -> None:
    """tau . dq = d/dt (KE + PE) along a smooth trajectory (central differences)."""
    t = np.linspace(0.0, 0.5, 41)
    step = 1e-5
    q, dq, ddq = _trajectory(7, t)
    qp, dqp, _ = _trajectory(7, t + step)
    qm, dqm, _ = _trajectory(7, t - step)
    power = np.array([biped.inverse_dynamics(*s)[0] @ s[1] for s in zip(q, dq, ddq, strict=True)])
    e_plus = np.array([sum(biped.energy(a, b)) for a, b in zip(qp, dqp, strict=True)])
    e_minus = np.array([sum(biped.energy(a, b)) for a, b in zip(qm, dqm, strict=True)])
    de_dt = (e_plus - e_minus) / (2 * step)
    assert np.max(np.abs(power)) > 10.0  # a non-trivial check
    np.testing.assert_allclose(de_dt, power, rtol=0, atol=1e-6 * np.max(np.abs(power)))


def test_grf_and_angular_momentum(biped: ReferenceBiped) -> None:
    """grf (momentum balance) = floating-base Lagrange multiplier; dL_foot/dt = tau_v + m g x."""
    m, g = RABBIT.total_mass, RABBIT.gravity
    step = 1e-5
    t = np.linspace(0.0, 0.5, 11)
    q, dq, ddq = _trajectory(7, t)
    qp, dqp, _ = _trajectory(7, t + step)
    qm, dqm, _ = _trajectory(7, t - step)
    zero2 = np.zeros(2)
    for i in range(len(t)):
        tau, grf = biped.inverse_dynamics(q[i], dq[i], ddq[i])
        q7 = np.concatenate([zero2, q[i]])
        dq7 = np.concatenate([zero2, dq[i]])
        gen7 = biped.mass_matrix7(q7) @ np.concatenate([zero2, ddq[i]]) + biped.bias7(q7, dq7)
        np.testing.assert_allclose(gen7[:2], grf, atol=1e-8 * np.max(np.abs(grf)))
        np.testing.assert_allclose(gen7[2:], tau, atol=1e-8 * np.max(np.abs(tau)))
        a_com = biped.com_acceleration(q[i], dq[i], ddq[i])
        np.testing.assert_allclose(grf, m * a_com - m * GRAVITY_VEC, atol=1e-9)

        def ang(qq: np.ndarray, dd: np.ndarray) -> float:
            return biped.angular_momentum(np.concatenate([zero2, qq]), np.r_[zero2, dd], zero2)

        dl_dt = (ang(qp[i], dqp[i]) - ang(qm[i], dqm[i])) / (2 * step)
        assert dl_dt == pytest.approx(tau[0] + m * g * biped.com(q[i])[0], rel=1e-6, abs=1e-6)


def test_angular_momentum_sign(biped: ReferenceBiped) -> None:
    """A straight robot rotating forward (dq1 > 0) about its foot has L_y > 0."""
    q7 = np.zeros(7)
    dq7 = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0])
    assert biped.angular_momentum(q7, dq7, np.zeros(2)) > 0
    np.testing.assert_allclose(biped.com_velocity(np.zeros(5), dq7[2:])[1], 0.0, atol=1e-12)
    assert biped.com_velocity(np.zeros(5), dq7[2:])[0] > 0


def test_impact(biped: ReferenceBiped, rng: np.random.Generator) -> None:
    m = RABBIT.total_mass
    q = Q_FINAL
    q7 = np.concatenate([np.zeros(2), q])
    strike = biped.points(q)["swing_foot"]
    for _ in range(3):
        dq = rng.normal(scale=1.0, size=5)
        dq7_minus = np.concatenate([np.zeros(2), dq])
        dq7_plus, impulse = biped.impact(q, dq)
        assert dq7_plus.shape == (7,) and impulse.shape == (2,)
        jac = biped.swing_foot_jacobian7(q7)
        np.testing.assert_allclose(jac @ dq7_plus, 0.0, atol=1e-10)
        np.testing.assert_allclose(
            biped.mass_matrix7(q7) @ (dq7_plus - dq7_minus), jac.T @ impulse, atol=1e-10
        )
        l_minus = biped.angular_momentum(q7, dq7_minus, strike)
        l_plus = biped.angular_momentum(q7, dq7_plus, strike)
        assert l_plus == pytest.approx(l_minus, rel=1e-10, abs=1e-10)
        # Linear momentum jumps by the impulse.
        v_minus = biped.com_velocity(q, dq7_minus[2:])
        v_plus = biped.com_velocity(q, dq7_plus[2:]) + dq7_plus[:2]
        np.testing.assert_allclose(m * (v_plus - v_minus), impulse, atol=1e-10)
    np.testing.assert_allclose(biped.stance_foot_jacobian7(q7), np.eye(2, 7), atol=0)


def test_table2_relabel_and_feet(biped: ReferenceBiped) -> None:
    np.testing.assert_allclose(relabel(Q_FINAL), Q_INITIAL, atol=1e-4)
    np.testing.assert_allclose(relabel(relabel(Q_FINAL)), Q_FINAL, atol=1e-15)
    foot_initial = biped.points(Q_INITIAL)["swing_foot"]
    foot_final = biped.points(Q_FINAL)["swing_foot"]
    np.testing.assert_allclose(foot_initial, [-0.40, -0.20], atol=1e-3)
    np.testing.assert_allclose(foot_final, [0.40, 0.20], atol=1e-3)
    assert segment_angles(Q_FINAL)[4] == pytest.approx(relabel(Q_FINAL)[0])


def test_relabel_geometry(biped: ReferenceBiped, rng: np.random.Generator) -> None:
    """After relabelling, the same body seen from the new stance foot."""
    q = rng.uniform(-1.0, 1.0, size=5)
    old, new = biped.points(q), biped.points(relabel(q))
    shift = old["swing_foot"]
    pairs = {
        "stance_foot": "swing_foot",
        "stance_knee": "swing_knee",
        "hip": "hip",
        "head": "head",
        "swing_knee": "stance_knee",
        "swing_foot": "stance_foot",
    }
    assert set(pairs) == set(POINT_NAMES)
    for new_name, old_name in pairs.items():
        np.testing.assert_allclose(new[new_name], old[old_name] - shift, atol=1e-12)
    np.testing.assert_allclose(biped.points(q)["stance_foot"], 0.0, atol=0)


def test_points_geometry(biped: ReferenceBiped, rng: np.random.Generator) -> None:
    q = rng.uniform(-1.0, 1.0, size=5)
    pts = biped.points(q)
    lengths = {
        ("stance_foot", "stance_knee"): RABBIT.tibia_length,
        ("stance_knee", "hip"): RABBIT.femur_length,
        ("hip", "head"): RABBIT.torso_length,
        ("hip", "swing_knee"): RABBIT.femur_length,
        ("swing_knee", "swing_foot"): RABBIT.tibia_length,
    }
    for (a, b), length in lengths.items():
        assert np.linalg.norm(pts[b] - pts[a]) == pytest.approx(length)
    # Straight upright: head right above the foot; torso along +z.
    upright = biped.points(np.zeros(5))
    np.testing.assert_allclose(upright["head"], [0.0, 0.4 + 0.4 + 0.625], atol=1e-12)
    np.testing.assert_allclose(upright["swing_foot"], [0.0, 0.0], atol=1e-12)
    com_upright = biped.com(np.zeros(5))
    z_expected = (
        2 * 3.2 * (0.4 - 0.128) + 2 * 6.8 * (0.8 - 0.163) + 20 * (0.8 + 0.2)
    ) / RABBIT.total_mass
    np.testing.assert_allclose(com_upright, [0.0, z_expected], atol=1e-12)
    _, potential = biped.energy(np.zeros(5), np.zeros(5))
    assert potential == pytest.approx(RABBIT.total_mass * RABBIT.gravity * z_expected)


def test_params_are_bound(rng: np.random.Generator) -> None:
    """A different parameter set changes the model (no stale cache)."""
    heavy = PlanarBipedParams(
        torso_mass=30.0,
        torso_inertia=2.22,
        torso_length=0.625,
        torso_com=0.2,
        femur_mass=6.8,
        femur_inertia=1.08,
        femur_length=0.4,
        femur_com=0.163,
        tibia_mass=3.2,
        tibia_inertia=0.93,
        tibia_length=0.4,
        tibia_com=0.128,
    )
    q = rng.uniform(-1.0, 1.0, size=5)
    _, grf = reference_biped(heavy).inverse_dynamics(q, np.zeros(5), np.zeros(5))
    assert grf[1] == pytest.approx(50.0 * 9.81)
