"""The paper's climb, solved once (slow): limits on the dense grid, independent metrics."""

from __future__ import annotations

import numpy as np
import pytest
from reference_model import reference_biped

import rabbit_pin as rp
from rabbit_pin.cli import main
from rabbit_pin.problem import TABLE2_END, TABLE2_START
from rabbit_pin.solution import Solution

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("climb")
    code = main(["climb", "--output", str(out), "-q"])
    return code, Solution.load(out), out


def test_default_climb_is_a_feasible_optimum(solved):
    code, sol, out = solved
    assert code == 0 and sol.success, sol.message
    m = sol.metrics
    assert m["max_abs_u_all"] <= 150.0
    assert m["max_abs_dq"] <= 10.0 + 1e-6
    assert m["max_friction"] <= 0.69 + 1e-6
    assert m["min_fz"] >= 10.0 - 1e-6
    assert m["min_clearance"] >= 0.02 - 1e-6 and m["min_clearance_slack"] >= -1e-6
    assert m["max_abs_tau_v"] <= 1.0 + 1e-6
    assert np.abs(sol.q[0] - TABLE2_START).max() <= 1e-9
    assert np.abs(sol.q[-1] - TABLE2_END).max() <= 1e-9
    assert len(sol.t) == 401  # 10x the optimizer's 41 samples
    for name in ("torques", "friction", "angles", "stick"):
        assert (out / f"{name}.png").stat().st_size > 10_000


def test_metrics_recomputed_through_the_independent_model(solved):
    _, sol, _ = solved
    ref = reference_biped()
    tau, grf = ref.inverse_dynamics_batch(sol.q, sol.dq, sol.ddq)
    m = sol.metrics
    np.testing.assert_allclose(sol.u, tau[:, 1:], rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(m["max_abs_u"], np.abs(tau[:, 1:]).max(axis=0), rtol=1e-7)
    assert m["max_abs_tau_v"] == pytest.approx(np.abs(tau[:, 0]).max(), rel=1e-6, abs=1e-7)
    assert m["max_friction"] == pytest.approx(np.max(np.abs(grf[:, 0]) / grf[:, 1]), rel=1e-7)
    assert m["min_fz"] == pytest.approx(grf[:, 1].min(), rel=1e-9)
    assert m["max_abs_dq"] == pytest.approx(np.abs(sol.dq).max(), rel=1e-12)
    # the trajectory itself is the saved polynomial, and its derivatives are consistent
    q, dq, ddq = sol.polynomial.evaluate(sol.t)
    np.testing.assert_allclose(sol.q, q, atol=1e-12)
    np.testing.assert_allclose(np.gradient(sol.q, sol.t, axis=0)[1:-1], dq[1:-1], atol=2e-3)
    # the reported cost agrees with a fine trapezoid of the independent torques
    fine = np.trapezoid(np.sum(tau[:, 1:] ** 2, axis=1), sol.t)
    assert sol.cost == pytest.approx(fine, rel=1e-4)
    # clearance: the swing tibia from the reference's own points, sampled densely
    pts = [ref.points(q) for q in sol.q]
    foot = np.array([p["swing_foot"] for p in pts])
    knee = np.array([p["swing_knee"] for p in pts])
    s = np.linspace(0.0, 1.0, 401)
    seg = foot[:, None] + s[:, None] * (knee - foot)[:, None]
    T = sol.problem.duration
    full = (sol.t >= 0.1 * T) & (sol.t <= 0.9 * T)
    dist = sol.problem.stairs.distance(seg).min(axis=1)
    assert m["min_clearance"] == pytest.approx(dist[full].min(), abs=1e-4)


def test_view_html_of_the_climb(solved, tmp_path):
    _, _, out = solved
    html = tmp_path / "climb.html"
    assert main(["view", str(out), "--html", str(html), "--steps", "2"]) == 0
    assert html.stat().st_size > 100_000


def test_viewer_plays_a_solution(solved):
    from rabbit_pin.viewer import Viewer

    _, sol, _ = solved
    with Viewer(rp.load_rabbit()) as viewer:
        times, frames = viewer.replay_solution(sol, steps=2)
        assert viewer.url.startswith("http://127.0.0.1:")
    assert frames.shape == (2 * (len(sol.t) - 1) + 1, 7)
    assert times[-1] == pytest.approx(2 * sol.problem.duration)


def test_analytic_gradients_at_the_optimum(solved):
    _, sol, _ = solved
    from rabbit_pin.formulations import TimePolynomial

    tr = TimePolynomial(rp.load_rabbit(), sol.problem)
    z = tr.param.decision(sol.coefficients)
    _, g = tr.cost(z, gradient=True)
    h = 1e-6
    num = np.array([(tr.cost(z + h * e) - tr.cost(z - h * e)) / (2 * h) for e in np.eye(len(z))])
    assert np.abs(num - g).max() < 1e-6 * np.abs(g).max()


@pytest.mark.parametrize("command, rise", [("descend", -0.2), ("walk", 0.0)])
def test_descent_and_level_walking_are_feasible(command, rise, tmp_path):
    assert main([command, "--output", str(tmp_path), "-q", "--no-figures"]) == 0
    sol = Solution.load(tmp_path)
    m, lim = sol.metrics, sol.problem.limits
    assert sol.success and sol.problem.stairs.rise == rise
    assert m["max_violation"] <= 1e-6
    assert m["max_abs_u_all"] <= lim.torque and m["max_abs_dq"] <= lim.speed + 1e-6
    assert m["max_friction"] <= lim.mu + 1e-6 and m["min_fz"] >= lim.normal_force - 1e-6
    assert m["min_clearance"] >= lim.clearance - 1e-6
    ref = reference_biped()
    tau, grf = ref.inverse_dynamics_batch(sol.q, sol.dq, sol.ddq)
    assert m["max_abs_tau_v"] == pytest.approx(np.abs(tau[:, 0]).max(), rel=1e-6, abs=1e-7)
    assert m["max_friction"] == pytest.approx(np.max(np.abs(grf[:, 0]) / grf[:, 1]), rel=1e-7)


def test_slsqp_reaches_a_feasible_optimum_of_the_climb():
    """The SQP route (the paper's family of methods) on the same problem and dense checks."""
    from rabbit_pin.problem import ClimbProblem
    from rabbit_pin.solve import solve

    sol = solve(ClimbProblem(), rp.load_rabbit(), solver="SLSQP")
    assert sol.success, sol.message
    assert sol.metrics["max_violation"] <= 1e-6
    assert sol.solver["method"] == "SLSQP"
    assert 300.0 < sol.cost < 600.0  # the trust-constr optimum is J = 496


@pytest.mark.parametrize("dense_factor", [1, 10])
def test_calibration_optimum_is_reached_by_multistart(dense_factor, tmp_path):
    """Issue 3's calibration: degree 4, Table 2 ends, 2 cm clearance from the first sample after
    lift-off; an independent implementation found J ~= 2.18e3 N^2 m^2 s with limits at the 41
    samples. Multi-start must do at least as well there, and on the 10x grid stay feasible."""
    args = ["climb", "--clearance-ramp", "0.025", "--starts", "10", "--dense-factor"]
    assert main([*args, str(dense_factor), "--output", str(tmp_path), "-q", "--no-figures"]) == 0
    sol = Solution.load(tmp_path)
    m = sol.metrics
    assert sol.success and m["max_violation"] <= 1e-6
    assert len(sol.t) == 40 * dense_factor + 1
    assert m["max_abs_dq"] <= 10.0 + 1e-6 and m["max_friction"] <= 0.69 + 1e-6
    assert m["min_fz"] >= 10.0 - 1e-6 and m["max_abs_tau_v"] <= 1.0 + 1e-6
    assert m["min_clearance"] >= 0.02 - 1e-6 and m["min_clearance_slack"] >= -1e-6
    if dense_factor == 1:
        assert sol.cost <= 2.185e3
    else:  # the dense grid costs a little more, but far less than the single start's 3.95e3
        assert sol.cost <= 2.4e3
    ref = reference_biped()
    tau, grf = ref.inverse_dynamics_batch(sol.q, sol.dq, sol.ddq)
    assert m["max_abs_tau_v"] == pytest.approx(np.abs(tau[:, 0]).max(), rel=1e-6, abs=1e-7)
    assert m["max_friction"] == pytest.approx(np.max(np.abs(grf[:, 0]) / grf[:, 1]), rel=1e-7)
