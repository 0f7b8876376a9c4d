"""Periodic steps (``rabbit_pin.transition``): the linear impact rows against the impact map
itself, the relabeled ends, the periodicity metric."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.errors import InvalidArgumentError
from rabbit_pin.formulations import PhaseFormulation, TimePolynomial
from rabbit_pin.solution import metrics
from rabbit_pin.transition import MIN_IMPULSE, MIN_LIFTOFF_SPEED


def test_periodic_rows_are_the_impact_map_through_the_polynomial(robot):
    """A_eq z - b_eq = dq(0) - impact(q(T), dq(T)).dq and the inequality rows are the
    impulse and lift-off conditions, recomputed for random decision vectors."""
    tr = TimePolynomial(robot, rp.ClimbProblem(periodic=True, degree=6))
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
    other = rp.stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4)  # feet placed, other posture
    p = rp.ClimbProblem(periodic=True, q_start=other.q_start)  # Table 2's q_end
    with pytest.raises(InvalidArgumentError, match="relabeled q_end") as info:
        rp.solve(p, robot)
    q_plus = np.round(robot.relabel(np.array(p.q_end), p.stance), 5).tolist()
    message = str(info.value)
    assert f"({q_plus}; max difference" in message
    assert message.endswith("a step that repeats needs q(0) = relabel(q(T))")


def test_the_paper_formulation_step_does_not_repeat(robot, paper):
    """The non-periodic optimum's own impact: a large velocity mismatch, reported."""
    sol = paper
    m = sol.metrics
    imp = robot.impact(sol.q[-1], sol.dq[-1], "left")
    assert m["periodicity_residual"] == pytest.approx(np.abs(sol.dq[0] - imp.dq).max())
    assert m["periodicity_residual"] > 1.0  # rad/s: it does not repeat
    assert "periodicity" not in m["violations"]


def test_phase_formulation_transition_rows_are_its_own_impact(robot):
    """The exact formulation's periodicity equalities and impact inequalities (impulse into
    the tread, inside the cone, old stance foot lifting off) against the impact map of its
    own end velocities, and their Jacobians against central differences."""
    p = rp.stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4, degree=6, periodic=True)
    tr = PhaseFormulation(robot, p.with_(zero_dynamics="exact"))
    mu, M = p.limits.mu, robot.total_mass
    s = np.arange(1, tr.degree) / tr.degree
    rng = np.random.default_rng(8)
    for rate in (2.0, 3.5):
        inner = tr.qa_start[:, None] + (tr.qa_end - tr.qa_start)[:, None] * s
        inner += 0.1 * rng.normal(size=inner.shape)
        x = np.concatenate((inner.ravel(), [rate]))
        e = tr.samples(x, np.array([0.0, 1.0]))
        imp = robot.impact(e.q[1], e.dq[1], p.stance)
        eq, _ = tr.equalities(x)
        np.testing.assert_allclose(eq[1:], e.dq[0] - imp.dq, atol=1e-9)
        g, G = tr.inequalities(x)
        F = imp.impulse
        np.testing.assert_allclose(
            g * np.array([M, M, M, 1.0]),  # impulse rows in N s, the lift-off row in m/s
            [
                MIN_IMPULSE - F[1],
                F[0] - mu * F[1],
                -F[0] - mu * F[1],
                MIN_LIFTOFF_SPEED - imp.liftoff_velocity[1],
            ],
            atol=1e-9,
        )
        h = 1e-6
        num = np.stack(
            [(tr.inequalities(x + h * d, False)[0] - tr.inequalities(x - h * d, False)[0]) / (2 * h)
             for d in np.eye(len(x))], axis=-1,
        )  # fmt: skip
        np.testing.assert_allclose(G, num, atol=1e-6 * max(1.0, np.abs(num).max()))


def test_periodic_metrics_report_the_lift_off(robot, paper):
    """Metrics of a periodic problem: the lift-off speed of the old stance foot right after
    the strike and its violation (MIN_LIFTOFF_SPEED - speed when positive)."""
    imp = robot.impact(paper.q[-1], paper.dq[-1], "left")
    p = paper.problem.with_(periodic=True)
    m = metrics(robot, p, paper.t, paper.q, paper.dq, paper.ddq)
    assert m["liftoff_speed"] == pytest.approx(imp.liftoff_velocity[1], rel=1e-9, abs=1e-12)
    assert m["violations"]["liftoff"] == pytest.approx(
        max(0.0, MIN_LIFTOFF_SPEED - imp.liftoff_velocity[1]), abs=1e-12
    )
    F = imp.impulse
    assert m["violations"]["impact"] == pytest.approx(
        max(0.0, MIN_IMPULSE - F[1], abs(F[0]) - p.limits.mu * F[1]), abs=1e-9
    )
    assert m["violations"]["periodicity"] == pytest.approx(np.abs(paper.dq[0] - imp.dq).max())


@pytest.mark.parametrize(
    "which, stance", [("robot", "left"), ("robot", "right"), ("lopsided", "right")]
)
def test_impact_metrics_of_the_strike_at_the_end(robot, request, which, stance):
    """impact_metrics of a made-up step: the strike of the step's last sample through the
    robot's impact map for that stance (also for a robot whose legs differ), |F_x| / F_z,
    and an infinite friction ratio for a strike that pulls the foot (F_z <= 0, the swing
    foot moving up at touch-down)."""
    from rabbit_pin.transition import impact_metrics

    p = rp.ClimbProblem(stance=stance)
    tr = TimePolynomial(robot, p)
    z = tr.param.straight_line() + 0.2 * np.random.default_rng(8).normal(size=tr.size)
    q, dq, _ = tr.param.polynomial(z).evaluate(np.linspace(0.0, p.duration, 21))
    robot = request.getfixturevalue(which)  # the motion's strike by this robot
    imp = robot.impact(q[-1], dq[-1], stance)
    m = impact_metrics(robot, p, q, dq)
    F = imp.impulse
    assert F[1] > 0.0 and F[0] != 0.0
    assert m["impact_impulse"] == [pytest.approx(F[0], rel=1e-12), pytest.approx(F[1], rel=1e-12)]
    assert m["impact_friction"] == pytest.approx(abs(F[0]) / F[1], rel=1e-12)
    assert m["liftoff_speed"] == pytest.approx(imp.liftoff_velocity[1], rel=1e-12)
    assert m["periodicity_residual"] == pytest.approx(np.abs(dq[0] - imp.dq).max(), rel=1e-12)
    soft = dq.copy()
    soft[-1] = dq[-1] * 0.5 / F[1]  # the impulse is linear in dq(T): F_z = 0.5 N s
    assert impact_metrics(robot, p, q, soft)["impact_friction"] == pytest.approx(
        abs(F[0]) / F[1], rel=1e-9
    )
    up = dq.copy()
    up[-1] = -dq[-1]  # the same posture, every velocity reversed: the strike pulls
    assert robot.impact(q[-1], up[-1], stance).impulse[1] < 0.0
    assert impact_metrics(robot, p, q, up)["impact_friction"] == float("inf")


def test_the_relabeled_end_is_quoted_to_five_decimals(robot):
    """A q_end of many decimals (a posture placed from the hip position): the message quotes
    its relabeling rounded to 5 decimals."""
    from rabbit_pin.transition import check_periodic_ends

    placed = rp.stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4)
    p = rp.ClimbProblem(periodic=True, q_end=placed.q_end)  # Table 2's q_start
    q_plus = robot.relabel(np.array(p.q_end), p.stance)
    assert np.any(np.round(q_plus, 6) != np.round(q_plus, 5))
    with pytest.raises(InvalidArgumentError) as info:
        check_periodic_ends(robot, p)
    assert f"relabeled q_end ({np.round(q_plus, 5).tolist()}; max difference" in str(info.value)
