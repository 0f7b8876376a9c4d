"""Bernstein polynomials in time (``rabbit_pin.trajectory``)."""

from __future__ import annotations

import numpy as np

from rabbit_pin.problem import TABLE2_END, TABLE2_START
from rabbit_pin.trajectory import Parametrization, Polynomial


def test_parametrization_meets_the_boundary_exactly():
    param = Parametrization(4, 0.5, np.array(TABLE2_START), np.array(TABLE2_END))
    z = np.random.default_rng(0).normal(size=param.size)
    q, dq, ddq = param.polynomial(z).evaluate(np.array([0.0, 0.5]))
    assert np.abs(q[0] - TABLE2_START).max() < 1e-12
    assert np.abs(q[1] - TABLE2_END).max() < 1e-12
    assert param.size == 15


def test_polynomial_derivatives_and_monomial_form():
    c = np.random.default_rng(1).normal(size=(5, 7))
    poly = Polynomial(c, 0.7)
    t = np.linspace(0.0, 0.7, 9)
    q, dq, ddq = poly.evaluate(t)
    h = 1e-6
    qp, dqp, _ = poly.evaluate(t + h)
    qm, dqm, _ = poly.evaluate(t - h)
    np.testing.assert_allclose(dq, (qp - qm) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(ddq, (dqp - dqm) / (2 * h), atol=1e-5)
    alpha = poly.monomial()  # the paper's q_k(t) = sum alpha_ki t^i
    np.testing.assert_allclose(q, (t[:, None] ** np.arange(7)) @ alpha.T, atol=1e-10)
