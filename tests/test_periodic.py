"""Periodic steps: the linear impact rows against the impact map itself, and a periodic solve."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.errors import InvalidArgumentError
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.model import ImpactMap
from rabbit_pin.problem import ClimbProblem, stair_problem
from rabbit_pin.solution import Solution
from rabbit_pin.solve import solve
from rabbit_pin.transition import MIN_LIFTOFF_SPEED


@pytest.fixture(scope="module")
def robot():
    return rp.load_rabbit()


def test_impact_is_linear_in_the_pre_impact_velocity(robot):
    q = np.array(ClimbProblem().q_end)
    imp = ImpactMap.at(robot, q, "left")
    rng = np.random.default_rng(3)
    for _ in range(5):
        dq = rng.normal(size=5)
        ref = robot.impact(q, dq, "left")
        assert np.allclose(imp.L @ dq, ref.dq, atol=1e-10)
        assert np.allclose(imp.K @ dq, ref.impulse, atol=1e-9)
        assert np.allclose(imp.V @ dq, ref.liftoff_velocity, atol=1e-10)


def test_periodic_rows_are_the_impact_map_through_the_polynomial(robot):
    """A_eq z - b_eq = dq(0) - impact(q(T), dq(T)).dq and the inequality rows are the
    impulse and lift-off conditions, recomputed for random decision vectors."""
    tr = TimePolynomial(robot, ClimbProblem(periodic=True, degree=6))
    A_eq, b_eq = tr.linear_equalities()
    G, h = tr.linear_inequalities()
    per = {"A_eq": A_eq, "b_eq": b_eq, "G": G, "h": h}
    rng = np.random.default_rng(4)
    mu = tr.problem.limits.mu
    for _ in range(5):
        z = tr.param.straight_line() + 0.3 * rng.normal(size=tr.size)
        q, dq, _ = tr.param.polynomial(z).evaluate(np.array([0.0, tr.problem.duration]))
        ref = robot.impact(q[1], dq[1], "left")
        assert np.allclose(per["A_eq"] @ z - per["b_eq"], dq[0] - ref.dq, atol=1e-9)
        g = (per["G"] @ z - per["h"]) * robot.total_mass  # impulse rows back to N s
        F = ref.impulse
        assert g[0] == pytest.approx(1e-3 - F[1], abs=1e-8)
        assert g[1] == pytest.approx(F[0] - mu * F[1], abs=1e-8)
        assert g[2] == pytest.approx(-F[0] - mu * F[1], abs=1e-8)
        lift = (per["G"][3] @ z - per["h"][3]) + 0.0
        assert lift == pytest.approx(MIN_LIFTOFF_SPEED - ref.liftoff_velocity[1], abs=1e-10)


def test_periodic_needs_relabeled_ends(robot):
    other = stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4)  # feet placed, other posture
    p = ClimbProblem(periodic=True, q_start=other.q_start)  # Table 2's q_end
    with pytest.raises(InvalidArgumentError, match="relabeled q_end"):
        solve(p, robot)


def test_the_paper_formulation_step_does_not_repeat(robot):
    """The non-periodic optimum's own impact: a large velocity mismatch, reported."""
    sol = solve(ClimbProblem(), robot, solver="SLSQP")
    m = sol.metrics
    imp = robot.impact(sol.q[-1], sol.dq[-1], "left")
    assert m["periodicity_residual"] == pytest.approx(np.abs(sol.dq[0] - imp.dq).max())
    assert m["periodicity_residual"] > 1.0  # rad/s: it does not repeat
    assert "periodicity" not in m["violations"]


@pytest.mark.slow
def test_periodic_climb_of_the_paper_stairs(robot, tmp_path):
    """Degree 6, hip 40 % of the tread behind the stance foot at lift-off (Table 2's ends
    admit no periodic step within the limits at degree 4-6): every limit of the climb, and the
    step repeats through its own impact, recomputed from solution.json."""
    p = stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4, degree=6, periodic=True)
    sol = solve(p, robot, solver="SLSQP")
    assert sol.success, sol.message
    sol.save(tmp_path)
    back = Solution.load(tmp_path)
    imp = robot.impact(back.q[-1], back.dq[-1], back.problem.stance)
    assert np.abs(back.dq[0] - imp.dq).max() <= 1e-6
    assert imp.impulse[1] > 0 and abs(imp.impulse[0]) <= 0.69 * imp.impulse[1] + 1e-9
    assert imp.liftoff_velocity[1] > 0
    assert np.abs(robot.relabel(back.q[-1]) - back.q[0]).max() <= 1e-3
    m = back.metrics
    assert m["max_abs_u_all"] <= 150 + 1e-6 and m["max_abs_dq"] <= 10 + 1e-6
    assert m["max_friction"] <= 0.69 + 1e-6 and m["max_abs_tau_v"] <= 1 + 1e-6
    assert m["min_clearance_slack"] >= -1e-6
