"""Exact zero dynamics (virtual constraints in a phase): quadratures, consistency, a solve."""

from __future__ import annotations

import json

import numpy as np
import pytest
from reference_model import reference_biped

import rabbit_pin as rp
from rabbit_pin.cli import main
from rabbit_pin.formulations import PhaseFormulation
from rabbit_pin.model.dynamics import mass_matrix
from rabbit_pin.problem import stair_problem
from rabbit_pin.solution import Solution


@pytest.fixture(scope="module")
def robot():
    return rp.load_rabbit()


@pytest.fixture(scope="module")
def tr(robot):
    p = stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4, degree=6, periodic=True)
    tr = PhaseFormulation(robot, p.with_(zero_dynamics="exact"))
    return tr


def _x(tr, rate=3.0):
    s = np.arange(1, tr.degree) / tr.degree
    inner = tr.qa_start[:, None] + (tr.qa_end - tr.qa_start)[:, None] * s
    inner[3] += 0.6 * np.sin(np.pi * s)  # swing knee bent
    return np.concatenate((inner.ravel(), [rate]))


def test_virtual_constraints_meet_the_boundary_configurations(tr):
    x = _x(tr)
    (q, _, _), _ = tr.geometry(x, np.array([0.0, 1.0]))
    assert np.allclose(q[0], tr.problem.q_start, atol=1e-12)
    assert np.allclose(q[1], tr.problem.q_end, atol=1e-12)
    assert np.allclose(q @ tr.c, [tr.theta_plus, tr.theta_minus], atol=1e-12)


def test_zero_dynamics_quadratures_against_a_fine_grid(tr, robot):
    """zeta = sigma^2/2 and t(theta) from the Chebyshev interpolants against a 20 001-point
    trapezoid of -g1 I and 1/theta_dot."""
    x = _x(tr)
    s = np.linspace(0.0, 1.0, 20001)
    (q, qp, _), _ = tr.geometry(x, s)
    zero = np.zeros_like(q)
    g1 = robot.inverse_dynamics(q, zero, zero, "left").tau_v
    inertia = np.einsum("ni,ni->n", mass_matrix(robot, q, "left")[:, 0, :], qp)
    integrand = -g1 * inertia * tr.span
    zeta_ref = 0.5 * (inertia[0] * x[-1]) ** 2 + np.concatenate(
        ([0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(s)))
    )
    m = tr.samples(x, s)
    t, dq = m.t, m.dq
    zeta = 0.5 * (inertia * (dq @ tr.c)) ** 2
    assert zeta.min() > 0.0
    assert np.allclose(zeta, zeta_ref, rtol=1e-7, atol=1e-7 * zeta_ref.max())
    rate = dq @ tr.c
    inv = tr.span / rate
    t_ref = np.concatenate(([0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(s))))
    assert np.allclose(t, t_ref, atol=1e-8)


def test_velocity_and_acceleration_are_consistent_along_the_step(tr):
    """theta_ddot from the unactuated row equals d(theta_dot)/dt of the integrated velocity
    (central differences in time): the step obeys the zero dynamics between samples too."""
    x = _x(tr)
    s = np.linspace(0.0, 1.0, 4001)
    m = tr.samples(x, s)
    t, q, dq, ddq = m.t, m.q, m.dq, m.ddq
    rate, acc = dq @ tr.c, ddq @ tr.c
    num = np.gradient(rate, t)
    assert np.allclose(num[5:-5], acc[5:-5], rtol=1e-4, atol=1e-4 * np.abs(acc).max())
    qd_num = np.gradient(q, t, axis=0)
    assert np.allclose(qd_num[5:-5], dq[5:-5], atol=1e-4 * np.abs(dq).max())


@pytest.fixture(scope="module")
def exact(tmp_path_factory):
    """The CLI's exact periodic climb (what the README quotes)."""
    out = tmp_path_factory.mktemp("exact")
    args = ["climb", "--exact", "--hip-back", "0.4", "--degree", "6", "--solver", "SLSQP"]
    assert main([*args, "--output", str(out), "-q", "--no-figures"]) in (0, 2)
    sol = Solution.load(out)
    assert sol.problem.zero_dynamics == "exact" and sol.problem.periodic
    return sol.problem, sol


@pytest.mark.slow
def test_exact_periodic_climb(robot, exact, tmp_path):
    """Periodic, tau_v = 0 along the step: every limit of the climb on the dense grid, tau_v
    through the independent sympy model, periodicity through the impact map from the file."""
    p, sol = exact
    assert sol.success, sol.message
    sol.save(tmp_path)
    back = Solution.load(tmp_path)
    assert back.basis.startswith("bernstein in s = (theta")
    m = back.metrics
    assert m["max_abs_tau_v"] <= 1e-6
    ref = reference_biped()
    tv = ref.inverse_dynamics_batch(back.q, back.dq, back.ddq)[0][:, 0]
    assert np.abs(tv).max() <= 1e-6
    imp = robot.impact(back.q[-1], back.dq[-1], "left")
    assert np.abs(back.dq[0] - imp.dq).max() <= 1e-6
    assert imp.impulse[1] > 0 and abs(imp.impulse[0]) <= 0.69 * imp.impulse[1] + 1e-9
    assert imp.liftoff_velocity[1] > 0
    assert back.t[-1] == pytest.approx(0.5, abs=1e-6)
    assert m["max_abs_u_all"] <= 150 + 1e-6 and m["max_abs_dq"] <= 10 + 1e-6
    assert m["max_friction"] <= 0.69 + 1e-6 and m["min_fz"] >= 10 - 1e-6
    assert m["min_clearance_slack"] >= -1e-6
    assert np.abs(back.q[0] - p.q_start).max() <= 1e-9
    assert np.abs(back.q[-1] - p.q_end).max() <= 1e-9


@pytest.mark.slow
def test_closed_loop_climb_of_ten_stairs_recovers_from_a_push(robot, exact, tmp_path, capsys):
    """Input-output linearization of the virtual constraints, torques saturated: 10 stairs
    with no slip, no scuff, valid impacts, from a pushed start back to the planned step; the
    return map's eigenvalues inside the unit circle."""
    _, sol = exact
    sol.save(tmp_path)
    assert main(["simulate", str(tmp_path), "--stairs", "10", "--perturb", "0.1"]) == 0
    out = capsys.readouterr().out
    assert "stable (all |eigenvalues| < 1)" in out
    data = json.loads((tmp_path / "simulation.json").read_text())
    steps = data["steps"]
    assert len(steps) == 10 and all(s["ok"] for s in steps)
    assert all(s["max_torque"] <= 150.0 + 1e-9 for s in steps)
    assert steps[0]["touchdown_time"] < 0.49  # the push shortens the first step ...
    assert abs(steps[-1]["touchdown_time"] - 0.5) < 1e-3  # ... and the gait returns to T
    assert data["poincare"]["max_abs_eigenvalue"] < 1.0
