"""The trust-region SQP (``rabbit_pin.solver.sqp``), the KKT check on the dense grid, and warm
re-solves from a neighbour's Solution (``rp.solve(initial=solution)``, ``rp.Planner``)."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.formulations import formulation_for
from rabbit_pin.solver.sqp import Model, kkt_check, kkt_residual, trust_region_sqp


def _disk_problem(target=(2.0, 1.0), line=None):
    """min |y - target|^2 s.t. |y|^2 <= 1 (and y0 + y1 = line): closed-form optimum."""
    t = np.asarray(target)

    def evaluate(y, jac):
        f = float((y - t) @ (y - t))
        c = np.array([y @ y - 1.0])
        e = np.zeros(0) if line is None else np.array([y[0] + y[1] - line])
        m = Model(f, None, None, c, None, e, None)
        if jac:
            m.g, m.H = 2.0 * (y - t), 2.0 * np.eye(2)
            m.C = 2.0 * y[None, :]
            m.E = np.zeros((0, 2)) if line is None else np.array([[1.0, 1.0]])
        return m

    return evaluate


def test_sqp_reaches_the_projection_on_the_disk_with_its_multiplier():
    """The nearest point of the unit disk to (2, 1) is (2, 1)/sqrt(5); the multiplier of
    |y|^2 <= 1 is sqrt(5) - 1 (from 2 (y - t) + 2 lambda y = 0)."""
    res = trust_region_sqp(_disk_problem(), np.array([0.0, -0.5]), maxiter=50)
    assert res.success, res.message
    np.testing.assert_allclose(res.x, np.array([2.0, 1.0]) / np.sqrt(5.0), atol=1e-6)
    assert res.multipliers[0] == pytest.approx(np.sqrt(5.0) - 1.0, rel=1e-4)


def test_sqp_from_an_infeasible_start_with_an_equality():
    """From far outside (3, 3) with y0 + y1 = 1: the optimum (1, 0) (the chord's point nearest
    to (2, 1) that is on the disk: (1, 0) and (0, 1) are the chord's ends, (1, 0) nearer)."""
    res = trust_region_sqp(_disk_problem(line=1.0), np.array([3.0, 3.0]), maxiter=80)
    assert res.success, res.message
    np.testing.assert_allclose(res.x, [1.0, 0.0], atol=1e-6)


def test_kkt_residual_is_zero_at_a_kkt_point_and_not_elsewhere():
    g = np.array([-2.0, 0.0])  # grad of (y0 - ... ) pushing +y0
    J = np.array([[1.0, 0.0], [0.0, 1.0]])  # y0 <= 0 active, y1 <= 0 inactive
    resid, comp, lam = kkt_residual(g, J, np.array([0.0, -1.0]))
    assert resid < 1e-12 and comp < 1e-12
    np.testing.assert_allclose(lam, [2.0, 0.0], atol=1e-12)
    resid, _, _ = kkt_residual(np.array([2.0, 0.0]), J, np.array([0.0, -1.0]))
    assert resid == pytest.approx(1.0)  # a gradient no multiplier >= 0 can cancel


def test_kkt_check_at_the_default_climb_and_off_it(default_climb, robot):
    """The solved climb is first-order optimal on the dense grid (what the Solution records),
    a point moved off it is not."""
    _, sol, _ = default_climb
    assert sol.solver["kkt"]["residual"] < 1e-4
    form = formulation_for(robot, sol.problem)
    x = form.decision(sol.coefficients)
    assert kkt_check(form, x)["residual"] < 1e-4
    moved = x + 1e-3 * np.random.default_rng(0).standard_normal(len(x))
    assert kkt_check(form, moved)["residual"] > 0.1


def test_warm_start_refuses_another_formulation(default_climb, robot):
    _, sol, _ = default_climb
    exact = rp.stair_problem(robot, zero_dynamics="exact", hip_back=0.4, degree=6)
    with pytest.raises(rp.InvalidArgumentError, match="exact"):
        rp.solve(exact, robot, initial=sol)
    deg6 = rp.stair_problem(robot, degree=6)
    with pytest.raises(rp.InvalidArgumentError, match=r"\(5, 7\)"):
        rp.solve(deg6, robot, initial=sol)


def test_planner_refuses_bad_input_before_any_solve(robot):
    with pytest.raises(TypeError, match="robot"):
        rp.Planner("rabbit")
    planner = rp.Planner(robot)
    with pytest.raises(rp.InvalidArgumentError, match="expected some of"):
        planner.solve(mu=0.5)
    with pytest.raises(rp.InvalidArgumentError):
        rp.Planner(robot, tread=-1.0)


#: Four of the issue's twelve pairs: from the 20 x 40 cm, 0.5 s optimum.
PAIRS = [{"rise": 0.19}, {"rise": 0.21}, {"tread": 0.42}, {"duration": 0.51}]


@pytest.mark.slow
@pytest.mark.parametrize("change", PAIRS, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_a_warm_re_solve_reaches_the_cold_optimum(default_climb, robot, change):
    """From the default climb's Solution, the neighbouring problem re-solved warm lands on the
    cold solve's optimum (cost within 1e-6 relative, both feasible) with no multi-start."""
    _, sol, _ = default_climb
    problem = rp.stair_problem(robot, **change)
    warm = rp.solve(problem, robot, initial=sol)
    cold = rp.solve(problem, robot)
    assert warm.success and cold.success, (warm.message, cold.message)
    assert "warm re-solve" in warm.message and warm.solver["starts"] == []
    assert warm.cost == pytest.approx(cold.cost, rel=1e-6)


@pytest.mark.slow
def test_planner_chains_warm_re_solves(robot):
    """A Planner's first solve is cold (the multi-start), the next ones warm from the last
    optimum, and each is the cold optimum of its problem."""
    planner = rp.Planner(robot, rise=0.1)
    first = planner.solve()
    assert first.success and first.solver["starts"]
    nxt = planner.solve(rise=0.11)
    assert nxt.success and "warm re-solve" in nxt.message
    cold = rp.solve(rp.stair_problem(robot, rise=0.11), robot)
    assert nxt.cost == pytest.approx(cold.cost, rel=1e-6)
    assert planner.last is nxt
