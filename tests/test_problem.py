"""Problem, parametrization, stairs and transcription: fast checks (no full solve)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.cli import main
from rabbit_pin.errors import SolutionFileError
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.problem import (
    TABLE2_END,
    TABLE2_START,
    ClimbProblem,
    Limits,
    boundary_configurations,
    stair_problem,
)
from rabbit_pin.solution import Solution
from rabbit_pin.solve import solve
from rabbit_pin.stairs import Stairs
from rabbit_pin.trajectory import Parametrization, Polynomial, basis


@pytest.fixture(scope="module")
def robot():
    return rp.load_rabbit()


@pytest.fixture(scope="module")
def tr(robot):
    return TimePolynomial(robot, ClimbProblem())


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


def test_quadrature_against_a_fine_grid(tr):
    z = tr.param.straight_line()
    t = np.linspace(0.0, tr.problem.duration, 20001)
    q, dq, ddq = tr.param.sample(z, basis(4, tr.problem.duration, t))
    u = tr.robot.inverse_dynamics(q, dq, ddq).u
    fine = np.trapezoid(np.sum(u**2, axis=1), t)
    assert tr.cost(z) == pytest.approx(fine, rel=1e-7)


def fd(f, z, h=1e-6):
    return np.stack([(f(z + h * e) - f(z - h * e)) / (2 * h) for e in np.eye(len(z))], -1)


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
    tr = TimePolynomial(robot, ClimbProblem(zero_dynamics="collocation"))
    z = tr.param.straight_line()
    val, jac = tr.equalities(z)
    num = fd(lambda x: tr.equalities(x, jac=False)[0], z)
    assert np.abs(num - jac).max() < 1e-6 * np.abs(num).max()


def test_linear_rows_are_the_speed_and_joint_limits(tr):
    z = tr.param.straight_line() + 0.3
    q, dq, _ = tr.param.sample(z, tr.grid_basis)
    lin = tr.linear_values(z)
    speed = lin.values[lin.kind == "speed"] * 10.0 + 10.0
    assert speed.max() == pytest.approx(np.abs(dq).max())


def test_stairs_distance():
    st = Stairs(0.4, 0.2)
    d = st.distance(np.array([[0.0, 0.05], [0.0, -0.01], [-0.25, 0.0], [-0.2, 0.1]]))
    np.testing.assert_allclose(d, [0.05, -0.01, 0.05, 0.1], atol=1e-12)
    # the tread ahead is 0.2 up: a point just below its nosing, behind the riser
    assert st.distance(np.array([0.19, 0.1])) == pytest.approx(0.01)
    p = np.random.default_rng(3).uniform(-0.8, 0.8, (50, 2))
    d, g = st.box_distances(p)
    h = 1e-7
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        num = (st.box_distances(p + e)[0] - st.box_distances(p - e)[0]) / (2 * h)
        np.testing.assert_allclose(g[..., k], num, atol=1e-5)
    # a tibia through the nosing has negative clearance even when its ends are clear
    a, b = np.array([0.1, 0.05]), np.array([0.3, 0.25])
    assert st.distance(a) > 0 and st.distance(b) > 0
    assert st.segment_clearance(a, b) < 0
    # the optimizer's nosing rows see a segment that grazes an edge between its sample points
    a, b = np.array([0.15, 0.15]), np.array([0.25, 0.25])  # through the nosing (0.2, 0.2)
    assert st.distance(a) > 0.02 and st.distance(b) > 0.02
    d = st.nosing_distances(a[None], b[None])[0]
    assert d.min() == pytest.approx(0.0, abs=1e-12)
    assert len(Stairs(0.4, 0.0).nosings()[0]) == 0 and len(Stairs(0.4, -0.2).nosings()[0]) == 2


def test_boundary_configurations_reproduce_table2(robot):
    q0, q1 = boundary_configurations(robot, Stairs(0.4, 0.2))
    np.testing.assert_allclose(q0, TABLE2_START, atol=1e-4)
    np.testing.assert_allclose(q1, TABLE2_END, atol=1e-4)


@pytest.mark.parametrize("rise", [-0.2, 0.0, 0.1])
def test_boundary_configurations_for_other_stairs(robot, rise):
    p = stair_problem(robot, rise=rise)
    st = Stairs(0.4, rise)
    pts0 = robot.points(np.array(p.q_start))
    pts1 = robot.points(np.array(p.q_end))
    np.testing.assert_allclose(pts0["swing_foot"], st.start_foot, atol=1e-12)
    np.testing.assert_allclose(pts1["swing_foot"], st.end_foot, atol=1e-12)
    np.testing.assert_allclose(robot.relabel(np.array(p.q_end)), p.q_start, atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"duration": 0.0}, "duration"),
        ({"duration": -1.0}, "duration"),
        ({"degree": 1}, "degree"),
        ({"duration": float("nan")}, "finite"),
        ({"q_start": (0.0, 0.0, float("inf"), 0.0, 0.0)}, "q_start"),
        ({"stance": "middle"}, "stance"),
        ({"zero_dynamics": "exact-ish"}, "zero_dynamics"),
    ],
)
def test_invalid_problems_fail_before_solving(kwargs, match):
    with pytest.raises(rp.InvalidArgumentError, match=match):
        ClimbProblem(**kwargs)


@pytest.mark.parametrize(
    "kwargs, match",
    [({"mu": 0.0}, "mu"), ({"mu": -1.0}, "mu"), ({"torque": float("nan")}, "finite")],
)
def test_invalid_limits(kwargs, match):
    with pytest.raises(rp.InvalidArgumentError, match=match):
        Limits(**kwargs)


def test_unreachable_rise(robot):
    with pytest.raises(rp.InvalidArgumentError, match="out of reach"):
        stair_problem(robot, rise=1.5)
    with pytest.raises(rp.InvalidArgumentError, match="swing foot"):
        TimePolynomial(robot, ClimbProblem(stairs=Stairs(0.4, 0.3)))  # Table 2 ends, wrong stairs


def test_cli_rejects_bad_requests(capsys):
    for argv in (
        ["climb", "--duration", "0"],
        ["climb", "--mu", "-1"],
        ["climb", "--degree", "1"],
        ["climb", "--rise", "1.5"],
        ["climb", "--tread", "nan"],
    ):
        assert main(argv) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("rabbit-pin climb: error:"), err


def test_iteration_limit_is_reported_as_failure(tmp_path, capsys):
    code = main(["climb", "--maxiter", "3", "--output", str(tmp_path), "--no-figures", "-q"])
    assert code == 2
    assert "FAILED" in capsys.readouterr().err
    sol = Solution.load(tmp_path)
    assert not sol.success and "did not converge" in sol.message


def test_solution_file_roundtrip_and_bad_files(robot, tmp_path):
    sol = solve(ClimbProblem(), robot, maxiter=2, max_rounds=1)
    assert not sol.success
    path = sol.save(tmp_path / "a")
    back = Solution.load(path)
    np.testing.assert_array_equal(back.q, sol.q)
    assert back.problem == sol.problem and back.metrics == sol.metrics
    d = json.loads(path.read_text())
    assert np.array(d["q"]).shape == (len(d["t"]), 5) and np.array(d["u"]).shape[1] == 4
    with pytest.raises(SolutionFileError, match="no such file"):
        Solution.load(tmp_path / "missing")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SolutionFileError, match="not a readable"):
        Solution.load(bad)
    d["q"] = d["q"][:-1]
    bad.write_text(json.dumps(d))
    with pytest.raises(SolutionFileError, match="shape"):
        Solution.load(bad)


def test_view_rejects_missing_or_corrupt_solution(tmp_path, capsys):
    assert main(["view", str(tmp_path)]) == 1
    (tmp_path / "solution.json").write_text('{"t": [0, 1]')
    assert main(["view", str(tmp_path)]) == 1
    (tmp_path / "solution.json").write_text('{"format": "rabbit_pin.solution/1", "t": [0]}')
    assert main(["view", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(e.startswith("rabbit-pin view: error:") for e in err), err
