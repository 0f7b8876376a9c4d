"""The trust-region SQP's contract on small hand-made NLPs with known optima and multipliers, the
KKT measures on constructed points, and what a caller of the warm re-solve, the Planner and
the Solution's verdict sees (issue #30's hand-planted mutation pass; each test names the
behaviour it pins down, the comments the mutant it was written against)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.formulations import formulation_for
from rabbit_pin.solution import FEASIBILITY_TOL
from rabbit_pin.solver import planner as planner_module
from rabbit_pin.solver import sqp
from rabbit_pin.solver import starts as starts_module
from rabbit_pin.solver.driver import NOT_CERTIFIED
from rabbit_pin.solver.outcome import dense_report, make_solution
from rabbit_pin.solver.rounds import Rounds
from rabbit_pin.solver.sqp import RADIUS, Model, formulation_model, kkt_residual, trust_region_sqp
from rabbit_pin.solver.starts import (
    BENT_STARTS,
    DEFAULT_STARTS,
    DESCENT_STARTS,
    bent_line,
    bent_starts,
    default_starts,
    start_points,
)
from rabbit_pin.solver.warm import neighbour_grid, warm_solve


def _model(f, g, H, c, C, e, E, jac):
    m = Model(float(f), None, None, np.asarray(c, float), None, np.asarray(e, float), None)
    if jac:
        n = len(g)
        m.g, m.H = np.asarray(g, float), np.asarray(H, float)
        m.C = np.asarray(C, float).reshape(len(m.c), n)
        m.E = np.asarray(E, float).reshape(len(m.e), n)
    return m


def _circle(target):
    """min |y - target|^2 s.t. |y|^2 = 1 and y0 + 2 y1 <= 1.5."""
    t = np.asarray(target, float)

    def evaluate(y, jac):
        c, e = [y[0] + 2.0 * y[1] - 1.5], [y @ y - 1.0]
        return _model((y - t) @ (y - t), 2 * (y - t), 2 * np.eye(2), c, [[1, 2]], e, [2 * y], jac)

    return evaluate


def _maratos(y, jac):
    """Powell's example of the Maratos effect: min 2 (|y|^2 - 1) - y0 s.t. |y|^2 = 1; the
    optimum (1, 0), the multiplier -3/2 (4 y - e0 + 2 lambda y = 0)."""
    f = 2.0 * (y @ y - 1.0) - y[0]
    g = [4 * y[0] - 1, 4 * y[1]]
    return _model(f, g, 4 * np.eye(2), [], np.zeros((0, 2)), [y @ y - 1.0], [2 * y], jac)


def test_l1_violation_counts_an_equality_row_below_zero_as_violated():
    """The merit's violation is sum max(c, 0) + sum |e|: e = -0.5 violates as much as 0.5,
    and a satisfied inequality (c < 0) does not make up for it."""
    m = Model(0.0, None, None, np.array([-2.0, 0.25]), None, np.array([-0.5, 0.5]), None)
    assert m.violation() == pytest.approx(1.25)
    assert m.worst() == pytest.approx(0.5)
    # S1 (abs of the equality rows dropped)


def test_sqp_from_a_start_whose_linearization_is_infeasible_reaches_the_circle():
    """From (0.1, 0) the linearized |y|^2 = 1 needs a step of 4.95 > the radius 1: the first QPs
    are soft (their rows violated at a price); the SQP still lands on the circle's point
    nearest to (-2, -2), -(1, 1)/sqrt(2), with the equality's multiplier 2 sqrt(2) - 1 and
    none on the inactive y0 + 2 y1 <= 1.5."""
    res = trust_region_sqp(_circle((-2.0, -2.0)), np.array([0.1, 0.0]), maxiter=60)
    assert res.success, res.message
    np.testing.assert_allclose(res.x, -np.ones(2) / np.sqrt(2.0), atol=1e-6)
    np.testing.assert_allclose(res.multipliers, [0.0, 2.0 * np.sqrt(2.0) - 1.0], atol=1e-5)
    # S1 (|e| in the merit), S9 (|e + E p| in the predicted reduction of a soft step)


def test_sqp_soft_steps_on_an_equality_still_converge():
    """min y1^2 + 0.1 y0 s.t. y0^2 = 1 from y0 = 0.05 within a radius 0.1: the linearized
    equality is out of reach for several steps (soft QPs), which must still count as progress
    on |e|; the optimum is (1, 0) (the local one the steps head for), in a few iterations."""

    def evaluate(y, jac):
        H = np.diag([0.0, 2.0])
        g = [0.1, 2 * y[1]]
        e, E = [y[0] ** 2 - 1.0], [[2 * y[0], 0.0]]
        return _model(y[1] ** 2 + 0.1 * y[0], g, H, [], np.zeros((0, 2)), e, E, jac)

    res = trust_region_sqp(evaluate, np.array([0.05, 0.3]), maxiter=40, radius=0.1)
    assert res.success, res.message
    np.testing.assert_allclose(res.x, [1.0, 0.0], atol=1e-5)
    assert res.nit <= 20
    # S9


def test_an_infeasible_linearization_is_never_reported_as_converged():
    """y0 <= 0 and y0 >= 1e-7 have no common point, yet at y0 = 5e-8 both rows are within
    tol (1e-6) and the cost y1^2 is at its minimum: the QP has no solution (only its soft
    version), so no KKT point was found and the SQP must not say it converged."""

    def evaluate(y, jac):
        c, C = [y[0], 1e-7 - y[0]], [[1.0, 0.0], [-1.0, 0.0]]
        return _model(y[1] ** 2, [0.0, 2 * y[1]], 2 * np.eye(2), c, C, [], np.zeros((0, 2)), jac)

    res = trust_region_sqp(evaluate, np.array([5e-8, 0.0]), maxiter=10)
    assert not res.success and res.status != 0
    assert "converged" not in res.message
    # S2 (the convergence test accepting a soft step)


@pytest.mark.parametrize("angle", [0.1, 0.3, 0.5, 1.0])
def test_second_order_correction_beats_the_maratos_effect(angle):
    """On Powell's Maratos example, from points of the circle, the full SQP step raises the
    violation and the merit; the second-order correction makes it acceptable, so the SQP
    converges to (1, 0) with the multiplier -3/2 in a handful of iterations (without it, the
    radius collapses and 100 iterations do not get there)."""
    y0 = np.array([np.cos(angle), np.sin(angle)])
    res = trust_region_sqp(_maratos, y0, maxiter=30)
    assert res.success, res.message
    assert res.nit <= 15
    np.testing.assert_allclose(res.x, [1.0, 0.0], atol=1e-4)
    assert res.multipliers[0] == pytest.approx(-1.5, rel=1e-4)
    # S3 (the correction tried only when the violation fell)


def test_trust_radius_does_not_grow_after_a_step_inside_it():
    """min |y - (0.3, 0.2)|^2 inside the unit disk from 0: the exact Newton step (0.3, 0.2)
    lies inside the radius 1; the radius grows only after good steps that reach its boundary,
    so it stays 1 (and the SQP is done in two iterations)."""
    t = np.array([0.3, 0.2])

    def evaluate(y, jac):
        return _model((y - t) @ (y - t), 2 * (y - t), 2 * np.eye(2), [y @ y - 1], [2 * y], [], [],
                      jac)  # fmt: skip

    res = trust_region_sqp(evaluate, np.zeros(2), maxiter=10)
    assert res.success, res.message
    np.testing.assert_allclose(res.x, t, atol=1e-9)
    assert res.nit == 2
    assert res.radius == RADIUS
    assert [h["radius"] for h in res.history] == [RADIUS, RADIUS]
    # S4 (the boundary test dropped)


def test_trust_radius_grows_after_a_good_step_to_its_boundary():
    """The same problem with the target (3, 0) outside the disk, from 0 with radius 0.25: the
    first step goes to the boundary of the trust region and is good, so the radius doubles."""
    t = np.array([3.0, 0.0])

    def evaluate(y, jac):
        return _model((y - t) @ (y - t), 2 * (y - t), 2 * np.eye(2), [y @ y - 1], [2 * y], [], [],
                      jac)  # fmt: skip

    res = trust_region_sqp(evaluate, np.zeros(2), maxiter=40, radius=0.25)
    assert res.success, res.message
    np.testing.assert_allclose(res.x, [1.0, 0.0], atol=1e-6)
    assert res.history[0]["radius"] == pytest.approx(0.5)


def test_kkt_complementarity_is_lambda_times_the_rows_distance_from_its_bound():
    """A row 1e-3 inside its bound (c = -1e-3) carrying the multiplier 2 that cancels the
    gradient: the residual is 0 and the complementarity |lambda c| = 2e-3 (not 0: c <= 0 and
    lambda >= 0 make lambda c <= 0, its size is what measures the slack)."""
    g = np.array([-2.0, 0.0])
    J = np.array([[1.0, 0.0], [0.0, 1.0]])
    resid, comp, lam = kkt_residual(g, J, np.array([-1e-3, -0.5]))
    assert resid < 1e-12
    np.testing.assert_allclose(lam, [2.0, 0.0], atol=1e-12)
    assert comp == pytest.approx(2e-3)
    # S10 (abs dropped: max(lambda c, 0) is 0)


def test_kkt_check_counts_as_active_only_rows_with_a_positive_multiplier(robot, monkeypatch):
    """At the straight line of the default climb, hundreds of dense-grid rows are within
    ACTIVE_TOL of their limits (the candidates) but only a few carry a multiplier > 0: kkt_check's
    ``active`` is the number of those (plus the equalities), ``rows`` the candidates'."""
    form = formulation_for(robot, rp.stair_problem(robot))
    x = form.straight_line()
    seen = {}
    real = sqp.kkt_residual

    def spy(g, J, values, equalities=0):
        out = real(g, J, values, equalities)
        seen.update(values=values, equalities=equalities, lam=out[2])
        return out

    monkeypatch.setattr(sqp, "kkt_residual", spy)
    out = sqp.kkt_check(form, x)
    n_in = len(seen["values"]) - seen["equalities"]
    positive = int(np.count_nonzero(seen["lam"][:n_in] > 0.0))
    assert out["rows"] == len(seen["values"])
    assert out["active"] == positive + seen["equalities"]
    assert out["active"] < out["rows"]
    # S12 (rows with a zero multiplier counted)


def test_formulation_model_gradient_is_the_gradient_of_its_scaled_cost(robot):
    """formulation_model's Model has f = J / J(x0) (1 at the start) and g its gradient in the
    scaled variables y (x = T y): g against central differences of f."""
    form = formulation_for(robot, rp.stair_problem(robot, samples=7, dense_factor=2))
    x0 = form.straight_line()
    mask = np.zeros(len(form.path_rows(x0, jac=False).values), bool)
    n = len(x0)
    T, evaluate = formulation_model(form, x0, mask, np.zeros((0, n)), np.zeros(0))
    y0 = np.linalg.solve(T, x0)
    m = evaluate(y0, True)
    assert m.f == pytest.approx(1.0)
    assert evaluate(y0, False).f == pytest.approx(1.0)
    y = y0 + 0.01 * np.random.default_rng(1).standard_normal(n)
    m = evaluate(y, True)
    h = 1e-6
    fd = np.array([(evaluate(y + h * e, False).f - evaluate(y - h * e, False).f) / (2 * h)
                   for e in np.eye(n)])  # fmt: skip
    np.testing.assert_allclose(m.g, fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max())
    # S13 (the gradient not divided by the cost's scale)


# ------------------------------------------------------------- warm re-solves and the Planner
@pytest.fixture(scope="module")
def neighbour(robot):
    """The default climb solved from its first start alone (a fraction of a second): the
    neighbour the warm re-solves start from."""
    sol = rp.solve(rp.stair_problem(robot), robot, starts=1, workers=1)
    assert sol.success, sol.message
    return sol


def test_neighbour_grid_is_scaled_to_the_new_duration(robot):
    """A neighbour's optimizer grid (times in [0, its grid_end]) is carried to a problem of
    another duration in that problem's times: 0.5 s -> 0.6 s scales every point by 1.2."""
    form = formulation_for(robot, rp.stair_problem(robot, duration=0.6))
    sol = SimpleNamespace(solver={"grid": [0.0, 0.1, 0.25, 0.5], "grid_end": 0.5})
    np.testing.assert_allclose(neighbour_grid(form, sol), [0.0, 0.12, 0.3, 0.6])
    # W1 (the grid not scaled)


def test_warm_re_solve_honours_the_callers_max_rounds(robot, neighbour):
    """The 42 cm tread from the 40 cm optimum takes two rounds (the first one's optimum
    violates a limit between samples); with max_rounds=1 the warm re-solve stops after one."""
    problem = rp.stair_problem(robot, tread=0.42)
    free = warm_solve(problem, robot, neighbour, "analytic", 2000, 6, None)
    assert len(free.solver["rounds"]) >= 2
    one = warm_solve(problem, robot, neighbour, "analytic", 2000, 1, None)
    assert len(one.solver["rounds"]) == 1
    # W3 (max_rounds ignored)


def test_warm_re_solve_honours_the_callers_maxiter(robot, neighbour):
    """With maxiter=3 no round of the warm re-solve takes more than 3 SQP iterations (it needs
    about 7 from the neighbour), and the message says the limit stopped it."""
    problem = rp.stair_problem(robot, tread=0.42)
    sol = warm_solve(problem, robot, neighbour, "analytic", 3, 6, None)
    assert all(r["iterations"] <= 3 for r in sol.solver["rounds"])
    assert sol.iterations <= 3 * len(sol.solver["rounds"])
    assert "iteration limit (3)" in sol.message and not sol.success
    # W2 (maxiter ignored: WARM_MAXITER)


class _FakeSolve:
    """Stands for rabbit_pin.solve in the Planner: records each call's problem and initial,
    returns a stub solution with the next success flag."""

    def __init__(self, outcomes):
        self.outcomes, self.calls = list(outcomes), []

    def __call__(self, problem, robot, initial=None, **options):
        self.calls.append(SimpleNamespace(problem=problem, initial=initial))
        return SimpleNamespace(success=self.outcomes.pop(0), problem=problem)


def test_planner_keeps_its_last_optimum_when_a_solve_fails(robot, monkeypatch):
    """A failed solve is returned but is not the Planner's last optimum: the next solve still
    starts warm from the last successful one."""
    fake = _FakeSolve([True, False, True])
    monkeypatch.setattr(planner_module, "solve", fake)
    planner = rp.Planner(robot)
    first = planner.solve()
    failed = planner.solve(rise=0.3)
    assert not failed.success and planner.last is first
    planner.solve(rise=0.21)
    assert [c.initial for c in fake.calls] == [None, first, first]
    # P1 (a failed solve kept as the last optimum)


def test_planner_changes_stay_for_the_next_call(robot, monkeypatch):
    """Planner.solve(rise=0.11) changes the family: the next solve() without arguments is of
    the 11 cm rise too, and a later change of the tread keeps that rise."""
    fake = _FakeSolve([True, True, True])
    monkeypatch.setattr(planner_module, "solve", fake)
    planner = rp.Planner(robot, rise=0.1)
    planner.solve(rise=0.11)
    planner.solve()
    planner.solve(tread=0.42)
    rises = [c.problem.stairs.rise for c in fake.calls]
    treads = [c.problem.stairs.tread for c in fake.calls]
    assert rises == pytest.approx([0.11, 0.11, 0.11])
    assert treads[-1] == pytest.approx(0.42)
    # P2 (the changes not kept)


# ------------------------------------------------------------- the Solution a solve records
def _free_form(robot, **kw):
    form = formulation_for(robot, rp.stair_problem(robot, samples=7, dense_factor=2, **kw))
    x = form.straight_line()
    return form, x + 0.02 * np.random.default_rng(0).standard_normal(x.shape)


def test_dense_report_measures_the_problem_as_solved(robot):
    """With a free boundary posture, x's posture is not the problem's nominal one; the dense
    report's metrics are those of the problem as solved, so the motion starts and ends at
    its own boundary postures (boundary_error 0), not 1e-2 rad off the nominal ones."""
    form, x = _free_form(robot, free_posture=True)
    solved = form.solved_problem(x)
    assert np.abs(np.subtract(solved.q_start, form.problem.q_start)).max() > 1e-3
    _, _, met = dense_report(form, x)
    assert met["boundary_error"] < 1e-9
    # O1 (the metrics of the problem as given)


def _run(form, converged):
    run = Rounds(form, "sqp", "analytic", 10, None)
    run.converged, run.status = converged, 0 if converged else 1
    run.message = "converged" if converged else "iteration limit (10)"
    return run


def test_free_duration_grid_is_recorded_in_its_own_units(robot):
    """A free duration's grid is in s in [0, 1] (form.end 1): the Solution records grid_end 1,
    every grid point within [0, grid_end], and a warm re-solve of the same problem reads the
    grid back unchanged."""
    form, x = _free_form(robot, free_duration=(0.4, 0.6))
    assert form.solved_problem(x).duration != pytest.approx(1.0)
    sol = make_solution(form, x, robot, "sqp", "analytic", _run(form, False), 0.0, 0.0, [], {})
    assert sol.solver["grid_end"] == pytest.approx(1.0)
    assert max(sol.solver["grid"]) <= sol.solver["grid_end"]
    again = formulation_for(robot, sol.problem)
    np.testing.assert_allclose(neighbour_grid(again, sol), form.grid)
    # O2 (grid_end recorded as the duration)


def test_a_feasible_point_is_a_success_only_if_the_optimizer_converged(robot, neighbour):
    """The neighbour's optimum is feasible on the dense grid; recorded after a run that did
    not converge, the Solution is not a success (and its message says why); after a
    converged run it is."""
    form = formulation_for(robot, neighbour.problem)
    x = form.decision(neighbour.coefficients)
    stopped = make_solution(form, x, robot, "sqp", "analytic", _run(form, False), 0, 0, [], {})
    assert stopped.metrics["max_violation"] <= FEASIBILITY_TOL
    assert not stopped.success
    done = make_solution(form, x, robot, "sqp", "analytic", _run(form, True), 0, 0, [], {})
    assert done.success
    # O3 (success without the optimizer's convergence)


# ------------------------------------------------------------- the driver
def test_multistart_honours_the_callers_maxiter(robot):
    """With maxiter=2 no start of the multi-start takes more than 2 iterations (the first
    start alone needs about 25), and the solve says it hit the limit."""
    sol = rp.solve(rp.stair_problem(robot), robot, maxiter=2, starts=1, workers=1)
    assert sol.solver["starts"] and all(r["iterations"] <= 2 for r in sol.solver["starts"])
    assert not sol.success and "iteration limit (2)" in sol.message
    # D3 (the starts' cap START_MAXITER whatever maxiter)


def test_cold_fallback_of_a_warm_re_solve_keeps_maxiter_and_max_rounds(robot, neighbour):
    """A warm re-solve stopped by maxiter=3 falls back to the cold solve with the same
    maxiter=3 and max_rounds=1: its starts take at most 3 iterations, its one round stops at
    the limit of 3 iterations, and the message says the warm re-solve failed."""
    problem = rp.stair_problem(robot, tread=0.42)
    sol = rp.solve(problem, robot, initial=neighbour, maxiter=3, max_rounds=1, starts=1, workers=1)
    assert sol.message.startswith("the warm re-solve failed")
    cold = sol.message.split("solved cold:")[1]
    assert "iteration limit (3)" in cold
    assert max(r["iterations"] for r in sol.solver["starts"]) == 3
    assert len(sol.solver["rounds"]) <= 1
    # D4 (max_rounds and maxiter swapped)


def test_a_certificate_ending_infeasible_reports_the_slsqp_optimum_on_its_grid(robot, monkeypatch):
    """If the certificate says it converged but its point violates a limit on the dense grid,
    the solve reports the feasible SLSQP optimum it started from (not certified, status 3),
    with that optimum's grid (not the one the certificate grew)."""
    seen = {}

    def no_early(self, x):
        return None, ["stubbed"]

    def bad_certify(self, x, max_rounds=6):
        seen["x"], seen["grid"] = np.array(x), np.array(self.form.grid)
        self.form.set_grid(np.concatenate((self.form.grid, [0.0123, 0.4567])))
        self.converged, self.status, self.message = True, 0, "stub: converged"
        return x + 0.05 * np.random.default_rng(3).standard_normal(len(x))

    monkeypatch.setattr(Rounds, "certificate", no_early)
    monkeypatch.setattr(Rounds, "certify", bad_certify)
    sol = rp.solve(rp.stair_problem(robot), robot, starts=1, workers=1)
    assert "x" in seen
    form = formulation_for(robot, sol.problem)
    np.testing.assert_allclose(form.decision(sol.coefficients), seen["x"], atol=1e-9)
    assert sol.status == NOT_CERTIFIED and "not certified" in sol.message
    assert sol.metrics["max_violation"] <= FEASIBILITY_TOL
    np.testing.assert_allclose(sol.solver["grid"], seen["grid"])
    # D1 (convergence trusted without the dense check), D2 (the grid not restored)


def test_start_count_in_the_message_counts_a_retried_start_once(robot):
    """On a 7-sample grid the first start fails after its dense-grid exchange and is solved
    again on the grid it grew: that is still one start ("start 0 of 1"), not two."""
    sol = rp.solve(rp.stair_problem(robot, samples=7, dense_factor=2), robot, starts=1, workers=1)
    assert any(r["retry"] for r in sol.solver["starts"])
    assert "start 0 of 1, solved again on the grid it grew" in sol.message
    # D6 (the retries counted as starts)


def test_the_sqp_certificate_reports_costs_in_the_problems_units(robot):
    """The certificate's progress entries (and the Solution's history) give J itself (N^2 m^2
    s, hundreds for the default climb), not J relative to its start (about 1)."""
    entries = []
    sol = rp.solve(rp.stair_problem(robot), robot, starts=1, workers=1, progress=entries.append)
    assert sol.success and entries
    for e in entries + list(sol.history):
        assert e["cost"] == pytest.approx(sol.cost, rel=1e-3)
    # A3 (the scaled cost recorded)


def test_the_sqp_certificate_honours_the_solves_maxiter(robot, neighbour):
    """A certificate started away from the optimum is cut at the solve's maxiter (2 here), not
    run to its own limit of 100 iterations."""
    form = formulation_for(robot, neighbour.problem)
    form.set_grid(np.asarray(neighbour.solver["grid"]))
    x = form.decision(neighbour.coefficients)
    x = x + 1e-2 * np.random.default_rng(5).standard_normal(len(x))
    run = Rounds(form, "sqp", "analytic", 2, None)
    run.message = "stub"
    run.certificate(x)
    assert run.records and all(r["iterations"] <= 2 for r in run.records)
    # A2 (the round's maxiter ignored by the SQP adapter)


# ------------------------------------------------------------- the multi-start's starts
def test_start_points_with_a_first_start_add_it_to_the_starts_asked(robot):
    """starts=3 with a given first start: that start, then 3 others (the bent lines, the
    first start not counted among them)."""
    form = formulation_for(robot, rp.stair_problem(robot))
    first = form.straight_line() + 0.01
    for n in (1, 3, 6):
        points = start_points(form, n, 0, first)
        assert len(points) == n + 1
        np.testing.assert_array_equal(points[0], first)
    assert len(start_points(form, 6, 0)) == 6
    # T5 (one start fewer with a first start)


def test_start_points_take_each_bend_for_every_posture_first(robot):
    """With a free posture, the deterministic starts are the first bend of every starting
    posture, then the second bend of every posture, ..."""
    form = formulation_for(robot, rp.stair_problem(robot, free_posture=True))
    lines = form.posture_starts()
    assert len(lines) > 1
    bends = bent_starts(form)
    points = start_points(form, 2 * len(lines), 0)
    expected = [bent_line(form, *d, line=line) for d in bends[:2] for line in lines]
    for got, want in zip(points, expected, strict=True):
        np.testing.assert_allclose(got, want)
    # T1 (posture-major order)


def test_default_starts_are_per_starting_posture(robot):
    """Without starts asked, a free posture's multi-start takes DEFAULT_STARTS for each of its
    starting postures; a fixed posture DEFAULT_STARTS."""
    free = formulation_for(robot, rp.stair_problem(robot, free_posture=True))
    assert default_starts(free) == len(free.posture_starts()) * DEFAULT_STARTS
    fixed = formulation_for(robot, rp.stair_problem(robot))
    assert default_starts(fixed) == DEFAULT_STARTS
    # T2


def test_level_ground_takes_the_climbs_bends_not_the_descents(robot):
    """The descent's bends are for a negative rise only: level ground (rise 0) and a climb
    take BENT_STARTS."""
    assert bent_starts(formulation_for(robot, rp.stair_problem(robot, rise=0.0))) == BENT_STARTS
    assert bent_starts(formulation_for(robot, rp.stair_problem(robot, rise=0.2))) == BENT_STARTS
    down = formulation_for(robot, rp.stair_problem(robot, rise=-0.15))
    assert bent_starts(down) == DESCENT_STARTS
    # T3 (rise <= 0 taken as a descent)


def test_multistart_retries_only_starts_whose_grid_grew(robot, monkeypatch):
    """No start feasible: a start whose re-solve failed after the dense-grid exchange is
    solved again on the grid it grew; one whose exchange added no point would only repeat
    the same solve, and is not."""
    form = formulation_for(robot, rp.stair_problem(robot))
    grid = np.asarray(form.grid)
    grown = np.sort(np.concatenate((grid, [0.0123])))
    calls = []

    def fake_jobs(jobs, workers, early=None):
        calls.append(jobs)
        out = []
        for _, _, k, z, g, _ in jobs:
            rec = {"start": k, "cost": 1.0, "violation": 1.0, "feasible": False, "iterations": 1,
                   "time": 0.0, "retry": g is not None, "z": z, "z0": z,
                   "grid": grown if k == 0 else grid, "outcome": "re-solve failed"}  # fmt: skip
            out.append(rec)
        return out

    monkeypatch.setattr(starts_module, "_run_jobs", fake_jobs)
    points = [form.straight_line(), form.straight_line() + 0.01]
    best, records = starts_module.multistart(form, points, 1)
    assert best is None
    assert [job[2] for job in calls[1]] == [0]
    assert [(r["start"], r["retry"]) for r in records] == [(0, False), (1, False), (0, True)]
    # T4 (a retry also where the grid did not grow)
