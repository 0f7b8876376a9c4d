"""Solutions (``rabbit_pin.solution``): metrics against independent models, the saved file."""

from __future__ import annotations

import json

import numpy as np
import pytest
from reference_model import reference_biped

import rabbit_pin as rp
from rabbit_pin.errors import SolutionFileError


@pytest.mark.slow
def test_metrics_recomputed_through_the_independent_model(default_climb):
    _, sol, _ = default_climb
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


def test_solution_file_roundtrip_and_bad_files(robot, tmp_path):
    sol = rp.solve(rp.ClimbProblem(), robot, maxiter=2, max_rounds=1)
    assert not sol.success
    path = sol.save(tmp_path / "a")
    back = rp.Solution.load(path)
    np.testing.assert_array_equal(back.q, sol.q)
    assert back.problem == sol.problem and back.metrics == sol.metrics
    d = json.loads(path.read_text())
    assert np.array(d["q"]).shape == (len(d["t"]), 5) and np.array(d["u"]).shape[1] == 4
    with pytest.raises(SolutionFileError, match="no such file"):
        rp.Solution.load(tmp_path / "missing")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SolutionFileError, match="not a readable"):
        rp.Solution.load(bad)
    d["q"] = d["q"][:-1]
    bad.write_text(json.dumps(d))
    with pytest.raises(SolutionFileError, match="shape"):
        rp.Solution.load(bad)
