"""The paper's formulation (``rabbit_pin.formulations.time_polynomial``): quadrature, analytic
gradients and Jacobians against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import (
    fd,
)

import rabbit_pin as rp
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.trajectory import basis


@pytest.fixture(scope="module")
def tr(robot):
    return TimePolynomial(robot, rp.ClimbProblem())


def test_quadrature_against_a_fine_grid(tr):
    z = tr.param.straight_line()
    t = np.linspace(0.0, tr.problem.duration, 20001)
    q, dq, ddq = tr.param.sample(z, basis(4, tr.problem.duration, t))
    u = tr.robot.inverse_dynamics(q, dq, ddq).u
    fine = np.trapezoid(np.sum(u**2, axis=1), t)
    assert tr.cost(z) == pytest.approx(fine, rel=1e-7)


def test_cost_gradient_and_constraint_jacobian_against_finite_differences(tr):
    z = tr.param.straight_line() + 0.1 * np.random.default_rng(2).normal(size=tr.size)
    J, g = tr.cost(z, gradient=True)
    num = fd(tr.cost, z)
    assert np.abs(num - g).max() < 1e-6 * np.abs(g).max()
    rows = tr.path_rows(z)
    num = fd(lambda x: tr.path_rows(x, jac=False).values, z)
    assert np.abs(num - rows.jacobian).max() < 1e-6 * max(1.0, np.abs(num).max())
    lin = tr.linear_values(z)
    num = fd(lambda x: tr.linear_values(x).values, z)
    np.testing.assert_allclose(lin.jacobian, num, atol=1e-6)


def test_collocation_jacobian(robot):
    tr = TimePolynomial(robot, rp.ClimbProblem(zero_dynamics="collocation"))
    z = tr.param.straight_line()
    val, jac = tr.equalities(z)
    num = fd(lambda x: tr.equalities(x, jac=False)[0], z)
    assert np.abs(num - jac).max() < 1e-6 * np.abs(num).max()


@pytest.mark.slow
def test_analytic_gradients_at_the_optimum(default_climb):
    _, sol, _ = default_climb
    from rabbit_pin.formulations import TimePolynomial

    tr = TimePolynomial(rp.load_rabbit(), sol.problem)
    z = tr.param.decision(sol.coefficients)
    _, g = tr.cost(z, gradient=True)
    h = 1e-6
    num = np.array([(tr.cost(z + h * e) - tr.cost(z - h * e)) / (2 * h) for e in np.eye(len(z))])
    assert np.abs(num - g).max() < 1e-6 * np.abs(g).max()


@pytest.mark.parametrize(("degree", "duration"), [(6, 0.6), (5, 0.35)])
def test_cost_of_other_steps_against_a_fine_trapezoid(robot, ref, degree, duration):
    """Gauss-Legendre J of another degree and duration, at a perturbed step, against a
    20 001-point trapezoid of the independent model's torques."""
    p = rp.stair_problem(robot, rise=0.1, degree=degree, duration=duration)
    tr = TimePolynomial(robot, p)
    z = tr.param.straight_line() + 0.05 * np.random.default_rng(7).normal(size=tr.size)
    t = np.linspace(0.0, duration, 20001)
    q, dq, ddq = tr.param.polynomial(z).evaluate(t)
    u = ref.inverse_dynamics_batch(q, dq, ddq)[0][:, 1:]
    fine = np.trapezoid(np.sum(u**2, axis=1), t)
    assert tr.cost(z) == pytest.approx(fine, rel=1e-6)
    assert tr.cost(z, gradient=True)[0] == pytest.approx(fine, rel=1e-6)
