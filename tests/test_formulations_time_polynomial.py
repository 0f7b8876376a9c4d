"""The paper's formulation (``rabbit_pin.formulations.time_polynomial``): quadrature, analytic
gradients and Jacobians against finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import fd, right_stance_step

import rabbit_pin as rp
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.trajectory import Polynomial, basis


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
@pytest.mark.xdist_group("default_climb")
def test_analytic_gradients_at_the_optimum(default_climb):
    _, sol, _ = default_climb
    from rabbit_pin.formulations import TimePolynomial

    tr = TimePolynomial(rp.load_rabbit(), sol.problem)
    z = tr.param.decision(sol.coefficients)
    _, g = tr.cost(z, gradient=True)
    h = 1e-6
    num = np.array([(tr.cost(z + h * e) - tr.cost(z - h * e)) / (2 * h) for e in np.eye(len(z))])
    assert np.abs(num - g).max() < 1e-6 * np.abs(g).max()


@pytest.mark.slow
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


# ---------------------------------------------------------------------- grid, samples, rows
def test_grid_and_samples_anywhere_are_the_polynomial(robot):
    """The optimizer's grid is the problem's uniform samples (a time equal to one up to
    rounding is not a second row); samples at any times, their Jacobians and the affine
    motion are those of the polynomial q(t) of the coefficients."""
    p = rp.ClimbProblem(samples=11)
    tr = TimePolynomial(robot, p)
    T = p.duration
    np.testing.assert_allclose(tr.grid, np.linspace(0.0, T, 11), rtol=0, atol=1e-12)
    assert tr.end == T and tr.size == 5 * (p.degree - 1)
    x = tr.param.straight_line() + 0.2 * np.random.default_rng(3).normal(size=tr.size)
    pts = np.array([0.01, 0.2, 0.33, 0.41])
    want = Polynomial(tr.coefficients(x), T).evaluate(pts)
    s = tr.samples(x, pts, jac=True)
    for got, ref in zip((s.q, s.dq, s.ddq), want, strict=True):
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    assert tr.samples(x, pts).jq is None and tr.quadrature(x)[0].jq is None  # jac=False
    # the Jacobians: q is linear in x, so one step along a direction is exact
    e = np.random.default_rng(4).normal(size=tr.size)
    moved = tr.samples(x + e, pts)
    for got, jac, base in (
        (moved.q, s.jq, s.q),
        (moved.dq, s.jdq, s.dq),
        (moved.ddq, s.jddq, s.ddq),
    ):
        np.testing.assert_allclose(got, base + jac @ e, rtol=0, atol=1e-9)
    on_grid = tr.samples(x, jac=True)
    np.testing.assert_allclose(on_grid.q, Polynomial(tr.coefficients(x), T).evaluate(tr.grid)[0])
    np.testing.assert_allclose(on_grid.jq @ e, tr.samples(x + e).q - on_grid.q, atol=1e-9)
    t, q0, dq0, jq, jdq = tr.affine_motion(pts)
    np.testing.assert_array_equal(t, pts)
    np.testing.assert_allclose(q0 + jq @ x, s.q, atol=1e-12)
    np.testing.assert_allclose(dq0 + jdq @ x, s.dq, atol=1e-12)
    # set_grid sorts, merges times equal up to 1e-13 and keeps times 1e-11 apart
    tr.set_grid(np.array([0.3, 0.1, 0.1 + 1e-13, 0.2, 0.2 + 1e-11]))
    np.testing.assert_allclose(tr.grid, [0.1, 0.2, 0.2 + 1e-11, 0.3], rtol=0, atol=1e-15)
    np.testing.assert_allclose(tr.samples(x).q, tr.samples(x, tr.grid).q, atol=1e-12)


@pytest.mark.parametrize("mode", ["bound", "collocation"])
def test_path_rows_are_the_limits_of_the_mode(robot, mode):
    """Every path row kind the formulation lists is a kind of row it makes: tau_v rows in the
    "bound" mode only (the collocation mode makes it an equality)."""
    tr = TimePolynomial(robot, rp.ClimbProblem(zero_dynamics=mode, samples=11))
    want = {"torque", "friction", "normal", "clearance"} | ({"tau_v"} if mode == "bound" else set())
    assert set(tr.path_kinds) == want
    rows = tr.path_rows(tr.param.straight_line())
    assert want <= set(np.unique(rows.kind))
    assert ("tau_v" in set(rows.kind)) == (mode == "bound")


@pytest.mark.parametrize("points", [1, 3])
def test_collocation_rows_are_tau_v_at_the_gauss_legendre_points(robot, points):
    """The collocation equalities are tau_v at the Gauss-Legendre points of [0, T] (one point:
    the middle of the step), through the robot's inverse dynamics of the polynomial."""
    p = rp.ClimbProblem(zero_dynamics="collocation", collocation_points=points)
    tr = TimePolynomial(robot, p)
    x = tr.param.straight_line() + 0.1
    nodes = 0.5 * p.duration * (np.polynomial.legendre.leggauss(points)[0] + 1.0)
    q, dq, ddq = Polynomial(tr.coefficients(x), p.duration).evaluate(nodes)
    want = robot.inverse_dynamics(q, dq, ddq, p.stance).tau_v
    got, _ = tr.equalities(x)
    assert got.shape == (points,)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)


def test_a_periodic_formulation_needs_relabeled_ends(robot):
    """Built for a periodic step, the formulation checks q(0) = relabel(q(T)) itself."""
    assert TimePolynomial(robot, rp.ClimbProblem(periodic=True)).problem.periodic
    other = rp.stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4)
    bad = rp.ClimbProblem(periodic=True, q_start=other.q_start)
    with pytest.raises(rp.InvalidArgumentError, match="is not the relabeled q_end"):
        TimePolynomial(robot, bad)


def test_cost_derivatives_follow_x_through_their_cache(robot):
    """The cost, its gradient and its Gauss-Newton Hessian at one x come from one evaluation
    (cached): asked again at the same x, after another x, or after x was changed in place,
    each is that of a fresh formulation; the Hessian is 2 sum_j w_j du_j^T du_j with du from
    central differences of the torques at the quadrature nodes; the weight-based torque unit
    of the initial guess is 1 for RABBIT."""
    from rabbit_pin.solver.starts import torque_unit

    p = rp.ClimbProblem()
    tr = TimePolynomial(robot, p)
    rng = np.random.default_rng(5)
    x1 = tr.param.straight_line() + 0.1 * rng.normal(size=tr.size)
    x2 = x1 + 0.1 * rng.normal(size=tr.size)

    def fresh(x):
        other = TimePolynomial(robot, p)
        return (*other.cost(x.copy(), gradient=True), other.cost_gauss_newton(x.copy()))

    J1, g1, H1 = fresh(x1)
    for x in (x1, x2, x1):
        J, g = tr.cost(x, gradient=True)
        H = tr.cost_gauss_newton(x)
        want = fresh(x)
        assert J == want[0] and tr.cost(x) == pytest.approx(J, rel=1e-12)
        np.testing.assert_array_equal(g, want[1])
        np.testing.assert_array_equal(H, want[2])
    x = x1 + 0.01  # a new point, cached as such
    tr.cost(x, gradient=True)
    x[3] += 0.05  # the optimizer may change its array in place
    np.testing.assert_array_equal(tr.cost(x, gradient=True)[1], fresh(x)[1])

    def u(y):
        s, _, _ = tr.quadrature(y)
        return robot.inverse_dynamics(s.q, s.dq, s.ddq, p.stance).u

    _, w, _ = tr.quadrature(x1)
    du = fd(u, x1)  # (n, 4, nx)
    np.testing.assert_allclose(H1, 2.0 * np.einsum("j,jiz,jiy->zy", w, du, du),
                               rtol=1e-5, atol=1e-6 * np.abs(H1).max())  # fmt: skip
    tr.clear_cache()  # forgets the derivatives, not how to compute them
    np.testing.assert_array_equal(tr.cost(x1, gradient=True)[1], g1)
    assert torque_unit(tr) == pytest.approx(1.0, rel=1e-12)
    # a non-periodic step in the "bound" mode has no nonlinear step rows
    assert not tr.has_equalities() and not tr.has_inequalities()
    assert tr.equalities(x1) is None and tr.inequalities(x1) is None
    s, dyn = tr.dynamics(x1)  # with derivatives unless told
    assert s.jq is not None and dyn.dtau_dx is not None


def test_the_reported_motion_has_the_exact_ends(robot):
    """The motion saved in a Solution: on a grid spanning [0, T] its first and last postures
    are the problem's q_start and q_end exactly (the Bernstein ends), elsewhere the samples;
    the samples know their times and which are strictly inside the step."""
    p = rp.ClimbProblem()
    tr = TimePolynomial(robot, p)
    x = tr.param.straight_line() + 0.1 * np.random.default_rng(9).normal(size=tr.size)
    T = p.duration
    t = np.linspace(0.0, T, 11)
    s, m = tr.samples(x, t), tr.motion(x, t)
    np.testing.assert_array_equal(s.t, t)
    np.testing.assert_array_equal(s.interior, (t > 0.0) & (t < T))
    np.testing.assert_array_equal(m.q[0], p.q_start)
    np.testing.assert_array_equal(m.q[-1], p.q_end)
    np.testing.assert_allclose(m.q, s.q, atol=1e-12)
    np.testing.assert_array_equal(m.q[1:-1], s.q[1:-1])
    np.testing.assert_array_equal(m.dq, s.dq)
    inner = t[2:-2]
    np.testing.assert_array_equal(tr.motion(x, inner).q, tr.samples(x, inner).q)


@pytest.mark.parametrize("T", [0.6, 0.6000000000000001, 0.7000000000000001, 0.1 * 7])
def test_the_grid_ends_exactly_at_lift_off_and_touch_down(robot, T):
    """Whatever the float T (np.linspace(0.4, 0.8, 5) gives 0.6000000000000001), the grid's
    ends are 0 and T exactly, so the touch-down rows the boundary posture fixes stay out of
    the problem, and a dense time within an ulp of a grid time is not a second point."""
    from rabbit_pin.limits import near_rows

    tr = TimePolynomial(robot, rp.stair_problem(robot, rise=0.1, duration=T))
    assert tr.grid[0] == 0.0 and tr.grid[-1] == T
    dense = tr.dense_grid
    tr.set_grid(np.concatenate((tr.grid, dense[::7] * (1 + 1e-15), [T * (1 - 1e-16)])))
    assert tr.grid[-1] == T and np.all(np.diff(tr.grid) > 1e-12)
    assert len(tr.grid) == len(np.unique(np.round(np.concatenate((tr.grid, dense[::7])), 9)))
    rows = tr.path_rows(tr.straight_line(), jac=False)
    G, h, info = tr.linear_path_rows()
    mask, _ = near_rows(tr, rows, G @ tr.straight_line() - h, info, set())
    at_ends = (rows.kind == "clearance") & ((rows.point == 0.0) | (rows.point == T))
    assert at_ends.sum() > 0 and not mask[at_ends].any()


@pytest.mark.slow
def test_a_duration_one_ulp_off_solves_like_the_round_one(robot):
    """T = 0.6000000000000001 (what np.linspace gives) solves as T = 0.6 does; with the grid
    rounded to 12 digits, its touch-down rows stayed in and trust-constr failed after 79 s."""
    sols = [
        rp.solve(rp.stair_problem(robot, rise=0.1, duration=T), robot, workers=1, maxiter=300)
        for T in (0.6, 0.6000000000000001)
    ]
    assert all(s.success for s in sols)
    assert sols[1].cost == pytest.approx(sols[0].cost, rel=1e-6)


def test_the_grids_linear_rows_are_built_once_per_grid(robot):
    """linear_path_rows at the grid is cached for that grid and rebuilt after set_grid: the
    same arrays while the grid stands, then the rows of the new grid (equal to a fresh
    formulation's on it)."""
    tr = TimePolynomial(robot, rp.ClimbProblem())
    first = tr.linear_path_rows()
    assert tr.linear_path_rows() is first
    grown = np.concatenate((tr.grid, [0.013, 0.257]))
    tr.set_grid(grown)
    G, h, info = tr.linear_path_rows()
    assert G.shape[0] > first[0].shape[0]
    fresh = TimePolynomial(robot, rp.ClimbProblem())
    fresh.set_grid(grown)
    G2, h2, info2 = fresh.linear_path_rows()
    np.testing.assert_array_equal(G, G2)
    np.testing.assert_array_equal(h, h2)
    np.testing.assert_array_equal(info.point, info2.point)
    dense = tr.linear_path_rows(tr.dense_grid)  # other points: not cached, not caching
    assert dense[0].shape[0] > G.shape[0] and tr.linear_path_rows()[0] is G


# ---------------------------------------------------------------------- round 8 (issue #17)
def test_merge_grid_snaps_and_merges_at_exactly_the_tolerance():
    """merge_grid sorts, snaps a point at most GRID_TOL from 0 or from the end onto it, and
    keeps one of points at most GRID_TOL apart (exactly GRID_TOL apart: one point); the grid
    is float64 whatever the points' type, and no points give an empty grid."""
    from rabbit_pin.formulations.base import GRID_TOL, merge_grid

    tol = GRID_TOL
    a = np.nextafter(np.nextafter(tol, 1.0), 1.0)  # a + tol is exact: b - a == tol
    b = a + tol
    assert b - a == tol and a > tol
    np.testing.assert_array_equal(merge_grid(np.array([0.3, tol, 0.6]), 0.6), [0.0, 0.3, 0.6])
    np.testing.assert_array_equal(merge_grid(np.array([1e-13, 0.3]), 0.6), [0.0, 0.3])
    np.testing.assert_array_equal(merge_grid(np.array([a]), b), [b])  # |a - end| = tol
    np.testing.assert_array_equal(merge_grid(np.array([2 * a]), 2 * b), [2 * a])  # 2 tol off
    np.testing.assert_array_equal(merge_grid(np.array([a, b, 0.5]), 1.0), [a, 0.5])
    np.testing.assert_array_equal(merge_grid(np.array([2 * a, 2 * b]), 1.0), [2 * a, 2 * b])
    one = merge_grid(np.array([0.1, 0.3, 0.6], dtype=np.float32), 0.6)
    assert one.dtype == np.float64
    np.testing.assert_array_equal(one, np.float32([0.1, 0.3, 0.6]).astype(float))
    empty = merge_grid(np.zeros(0), 0.6)
    assert empty.shape == (0,) and empty.dtype == np.float64


def test_the_cost_value_is_cached_per_value_of_x(tr):
    """Asked for J alone, the formulation keeps the last x's value: again at that x it is the
    same; after x changed in place, after another x and after clear_cache it is a fresh
    formulation's."""
    x = tr.straight_line() + 0.1 * np.random.default_rng(11).normal(size=tr.size)
    fresh = TimePolynomial(tr.robot, tr.problem)

    def want(y):
        fresh.clear_cache()
        return fresh.cost(y.copy())

    tr.clear_cache()
    J = tr.cost(x)
    assert J == want(x) and tr.cost(x) == J and tr.cost(x.copy()) == J
    x[2] += 0.05  # in place: the cache must have kept its own copy
    assert tr.cost(x) == want(x) != J
    tr.clear_cache()
    assert tr.cost(x) == want(x)
    tr.clear_cache()
    assert tr.cost(x + 0.01) == want(x + 0.01)


def test_the_row_cache_evaluates_the_rows_once_per_x(tr):
    """RowCache.get gives the formulation's path rows (the masked ones if given) and
    evaluates them once per value of x (nfev): again at an equal x it returns the same rows,
    after x changed in place or another x it evaluates anew."""
    from rabbit_pin.formulations.base import RowCache

    rng = np.random.default_rng(12)
    x1 = tr.straight_line() + 0.1 * rng.normal(size=tr.size)
    x2 = x1 + 0.1 * rng.normal(size=tr.size)
    cache = RowCache(tr)
    assert cache.nfev == 0
    r1 = cache.get(x1)
    np.testing.assert_array_equal(r1.values, tr.path_rows(x1).values)
    np.testing.assert_array_equal(r1.jacobian, tr.path_rows(x1).jacobian)
    assert cache.get(x1.copy()) is r1 and cache.nfev == 1
    r2 = cache.get(x2)
    np.testing.assert_array_equal(r2.values, tr.path_rows(x2).values)
    assert cache.nfev == 2
    y = x2.copy()
    assert cache.get(y) is r2 and cache.nfev == 2  # equal to the cached x
    y[0] += 0.05  # changed in place: not the cached x any more
    np.testing.assert_array_equal(cache.get(y).values, tr.path_rows(y).values)
    assert cache.nfev == 3 and cache.get(y) is cache.get(y.copy()) and cache.nfev == 3
    full = tr.path_rows(x1)
    mask = full.kind == "torque"
    assert 0 < mask.sum() < len(mask)
    masked = RowCache(tr, mask).get(x1)
    np.testing.assert_array_equal(masked.values, full.values[mask])
    np.testing.assert_array_equal(masked.jacobian, full.jacobian[mask])
    np.testing.assert_array_equal(masked.kind, full.kind[mask])


def test_tau_v_and_its_jacobian_at_any_points(tr):
    """tau_v_jacobian: tau_v of the robot's inverse dynamics at the given points (default the
    grid) and its derivative in x, against central differences."""
    x = tr.straight_line() + 0.1 * np.random.default_rng(13).normal(size=tr.size)
    pts = np.array([0.05, 0.21, 0.42])
    tau, J = tr.tau_v_jacobian(x, pts)
    s = tr.samples(x, pts)
    want = tr.robot.inverse_dynamics(s.q, s.dq, s.ddq, tr.problem.stance).tau_v
    assert tau.shape == (3,) and J.shape == (3, tr.size)
    np.testing.assert_allclose(tau, want, rtol=1e-10, atol=1e-9)
    num = fd(lambda y: tr.tau_v_jacobian(y, pts)[0], x)
    np.testing.assert_allclose(J, num, rtol=0, atol=1e-6 * np.abs(num).max())
    assert tr.tau_v_jacobian(x)[0].shape == tr.grid.shape


def test_a_formulation_without_step_rows_has_none(robot):
    """The protocol's defaults: a formulation that adds no step rows has no linear or
    nonlinear equalities or inequalities, reports nothing of its own, reports the motion as
    its samples, and is not affine in x unless it says how (the error names it)."""
    from rabbit_pin.formulations import Formulation

    class Bare(Formulation):
        size, end, path_kinds, affine_kinds = 0, 1.0, (), False
        grid = dense_grid = np.zeros(0)

        def samples(self, x, points=None, jac=False):
            return ("samples", points)

        def quadrature(self, x, jac=False): ...
        def set_grid(self, points): ...
        def coefficients(self, x): ...

    bare = Bare(robot, rp.ClimbProblem())
    x = np.zeros(0)
    assert not bare.has_equalities() and not bare.has_inequalities()
    assert bare.equalities(x) is None and bare.inequalities(x) is None
    assert bare.linear_equalities() is None and bare.linear_inequalities() is None
    assert bare.info(x) == {} and bare.extra_metrics(x) == {}
    assert bare.motion(x, "t") == ("samples", "t")
    with pytest.raises(NotImplementedError, match="^Bare is not affine in x$"):
        bare.affine_motion(None)


def test_the_local_affine_rows_of_a_motion_not_affine_in_x(robot):
    """A phase formulation's speed and joint-range rows come from the motion's local affine
    model: the same values with and without derivatives, no Jacobian when not asked, the
    motion's Jacobian (central differences) when asked; its linear rows are empty."""
    from rabbit_pin.formulations import PhaseFormulation

    p = rp.stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4, degree=6, periodic=True)
    ph = PhaseFormulation(robot, p.with_(zero_dynamics="exact", samples=7))
    x = ph.straight_line() + 0.01 * np.random.default_rng(14).normal(size=ph.size)
    with_jac = ph.local_affine_rows(x, ph.samples(x, jac=True), True)
    without = ph.local_affine_rows(x, ph.samples(x), False)
    assert without.jacobian is None and len(without.values) > 0
    np.testing.assert_allclose(without.values, with_jac.values, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(without.kind, with_jac.kind)

    def values(y):
        return ph.local_affine_rows(y, ph.samples(y), False).values

    num = fd(values, x)
    np.testing.assert_allclose(with_jac.jacobian, num, rtol=0, atol=1e-6 * np.abs(num).max())
    G, h, _ = ph.linear_path_rows()
    assert G.shape == (0, ph.size) and h.shape == (0,)


def test_only_the_collocation_mode_has_nonlinear_equalities(robot, tr):
    """has_equalities says, without evaluating them, whether equalities has rows."""
    col = TimePolynomial(robot, rp.ClimbProblem(zero_dynamics="collocation"))
    assert col.has_equalities() and col.equalities(col.straight_line()) is not None
    assert not tr.has_equalities() and tr.equalities(tr.straight_line()) is None


def test_the_reported_motion_replaces_only_the_ends_of_a_grid_spanning_the_step(robot, tr):
    """The motion's exact ends are those of a grid from 0 to T: points that start at 0 or
    end at T only (or neither) are the samples throughout, also for a step longer than 1 s."""
    x = tr.straight_line() + 0.1 * np.random.default_rng(15).normal(size=tr.size)
    T = tr.problem.duration
    others = (np.linspace(0.0, 0.4, 5), np.linspace(0.2, T, 5), [0.0, T, 0.3], [0.0, T, 0.7])
    for pts in map(np.array, others):  # the last two: not a grid ending at T
        np.testing.assert_array_equal(tr.motion(x, pts).q, tr.samples(x, pts).q)
    long = TimePolynomial(robot, rp.ClimbProblem(duration=1.2))
    y = long.straight_line() + 0.1
    pts = np.linspace(1.0, 1.2, 5)
    np.testing.assert_array_equal(long.motion(y, pts).q, long.samples(y, pts).q)
    assert np.abs(long.samples(y, pts).q[0] - np.array(long.problem.q_start)).max() > 1e-3


def test_the_periodic_rows_are_the_impact_map_of_the_motions_ends(robot, tr):
    """A periodic step's linear rows at any x: A x - b is dq(0) - dq+ (dq+ the relabeled
    post-impact velocity of the robot's impact at q_end, dq(T)), G x - h are the strike's
    limits: F_z >= MIN_IMPULSE, |F_x| <= mu F_z (over the mass), the old stance foot's lift-off
    speed >= MIN_LIFTOFF_SPEED; a non-periodic step has none."""
    from rabbit_pin.transition import MIN_IMPULSE, MIN_LIFTOFF_SPEED

    per = TimePolynomial(robot, rp.ClimbProblem(periodic=True))
    p = per.problem
    x = per.straight_line() + 0.2 * np.random.default_rng(16).normal(size=per.size)
    s = per.samples(x, np.array([0.0, p.duration]))
    imp = robot.impact(np.array(p.q_end), s.dq[1], p.stance)
    A, b = per.linear_equalities()
    np.testing.assert_allclose(A @ x - b, s.dq[0] - imp.dq, rtol=0, atol=1e-9)
    G, h = per.linear_inequalities()
    m, mu = robot.total_mass, p.limits.mu
    Fx, Fz = imp.impulse
    want = [MIN_IMPULSE / m - Fz / m, (Fx - mu * Fz) / m, (-Fx - mu * Fz) / m,
            MIN_LIFTOFF_SPEED - imp.liftoff_velocity[1]]  # fmt: skip
    np.testing.assert_allclose(G @ x - h, want, rtol=0, atol=1e-9)
    assert tr.linear_equalities() is None and tr.linear_inequalities() is None


def test_what_a_solution_records_of_the_formulation(tr):
    """info names the quadrature; decision inverts coefficients."""
    assert tr.info(None) == {"quadrature": f"Gauss-Legendre, {tr.problem.quadrature} nodes"}
    x = tr.straight_line() + 0.1 * np.random.default_rng(17).normal(size=tr.size)
    np.testing.assert_allclose(tr.decision(tr.coefficients(x)), x, rtol=0, atol=1e-12)


def test_the_cost_is_the_torques_of_the_problems_stance(lopsided):
    """For a robot whose right tibia is 5 cm longer, a right-stance step's J (alone or with
    its gradient) is the Gauss-Legendre sum of the squared torques of the right stance's
    inverse dynamics, not the left's."""
    p = right_stance_step(lopsided)
    tr = TimePolynomial(lopsided, p)
    x = tr.straight_line() + 0.05 * np.random.default_rng(18).normal(size=tr.size)
    s, w, _ = tr.quadrature(x)
    J = {leg: w @ np.sum(lopsided.inverse_dynamics(s.q, s.dq, s.ddq, leg).u ** 2, axis=1)
         for leg in ("left", "right")}  # fmt: skip
    assert abs(J["left"] - J["right"]) > 1e-3 * J["right"]
    assert tr.cost(x) == pytest.approx(J["right"], rel=1e-10)
    assert TimePolynomial(lopsided, p).cost(x, gradient=True)[0] == pytest.approx(
        J["right"], rel=1e-10
    )
