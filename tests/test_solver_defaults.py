"""The solver issue (#13): analytic derivatives of the phase formulation, the default
multi-start's determinism across worker counts, and the default command's optima."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.cli import main
from rabbit_pin.formulations import PhaseFormulation, formulation_for
from rabbit_pin.solver.starts import multistart, start_points


@pytest.fixture(scope="module")
def robot():
    return rp.load_rabbit()


@pytest.fixture(scope="module")
def phase(robot):
    p = rp.stair_problem(robot, hip_back=0.4, degree=6, zero_dynamics="exact")
    return PhaseFormulation(robot, p)


def _x(form, rate=3.0):
    s = np.arange(1, form.degree) / form.degree
    inner = form.qa_start[:, None] + (form.qa_end - form.qa_start)[:, None] * s
    inner[3] += 0.6 * np.sin(np.pi * s)  # swing knee bent
    return np.concatenate((inner.ravel(), [rate]))


def _central(fun, x, h=1e-6):
    return np.stack([(fun(x + h * e) - fun(x - h * e)) / (2 * h) for e in np.eye(len(x))], -1)


def test_phase_motion_sensitivities_against_finite_differences(phase):
    """d(t, T, q, dq, ddq)/dx through the zero-dynamics quadratures and the unactuated row."""
    x = _x(phase) + 0.01 * np.random.default_rng(1).standard_normal(phase.size)
    s = np.linspace(0.0, 1.0, 11)
    m = phase.samples(x, s, jac=True)
    for name, J in (("t", m.dt_dx), ("q", m.jq), ("dq", m.jdq), ("ddq", m.jddq)):
        num = _central(lambda y, n=name: getattr(phase.samples(y, s), n), x)
        assert np.abs(num - J).max() <= 1e-6 * max(1.0, np.abs(J).max()), name
    num = _central(lambda y: np.array(phase.samples(y, s).duration), x)
    assert np.abs(num - m.dT_dx).max() <= 1e-7


def test_phase_rows_cost_and_equalities_against_finite_differences(phase):
    x = _x(phase, 2.5)
    rows = phase.path_rows(x)
    num = _central(lambda y: phase.path_rows(y, jac=False).values, x)
    assert np.abs(num - rows.jacobian).max() <= 1e-6 * np.abs(rows.jacobian).max()
    assert {"momentum", "speed", "joint_range", "torque", "clearance"} <= set(rows.kind)
    _, g = phase.cost(x, gradient=True)
    num = _central(phase.cost, x)
    assert np.abs(num - g).max() <= 1e-6 * np.abs(g).max()
    for step in (phase.equalities, phase.inequalities):
        v, J = step(x)
        num = _central(lambda y, f=step: f(y, jac=False)[0], x)
        assert np.abs(num - J).max() <= 1e-6 * max(1.0, np.abs(J).max())


def test_tau_v_vanishes_along_the_phase_motion(phase, robot):
    m = phase.samples(_x(phase), np.linspace(0.0, 1.0, 201))
    tv = robot.inverse_dynamics(m.q, m.dq, m.ddq).tau_v
    assert np.abs(tv).max() <= 1e-9


def test_multistart_is_the_same_on_one_or_two_workers(robot):
    """Each start is independent and single-threaded; the best is chosen by (cost, index)."""
    form = formulation_for(robot, rp.ClimbProblem())
    points = start_points(form, 2, 0)
    one, rec1 = multistart(form, points, 1)
    two, rec2 = multistart(form, points, 2)
    assert one is not None and two is not None
    assert one["start"] == two["start"]
    np.testing.assert_array_equal(one["z"], two["z"])
    assert [r["cost"] for r in rec1] == [r["cost"] for r in rec2]
    assert [r["iterations"] for r in rec1] == [r["iterations"] for r in rec2]


def test_an_infeasible_exact_request_ends_fast_with_the_binding_limit(tmp_path, capfd):
    """Table 2's postures with periodicity: the seed fails, the exact solve is not attempted."""
    code = main(["climb", "--exact", "-o", str(tmp_path), "-q", "--no-figures"])
    err = capfd.readouterr().err
    assert code == 2
    assert "not solved: its seed" in err and "periodic" in err and "violated" in err
    sol = rp.Solution.load(tmp_path)
    assert not sol.success and sol.iterations == 0


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "best"),
    [
        ([], 494.75),  # the paper's climb
        (["--clearance-ramp", "0.025", "--dense-factor", "1"], 2182.32),  # limits at 41 samples
        (["--clearance-ramp", "0.025"], 2252.27),  # every limit on the 10x grid
    ],
)
def test_the_default_command_reaches_the_best_known_optimum(tmp_path, args, best):
    """No extra flag: the default multi-start and the trust-region SQP's certificate (the bound
    is the best optimum known, from the issue's independent IPOPT implementation), first-order
    optimal on the dense grid."""
    assert main(["climb", *args, "-o", str(tmp_path), "-q", "--no-figures"]) == 0
    sol = rp.Solution.load(tmp_path)
    assert sol.success and sol.metrics["max_violation"] <= 1e-6
    assert sol.cost <= best
    assert sol.solver["method"] == "sqp"
    assert any(r.get("certify") for r in sol.solver["rounds"])
    assert sol.solver["kkt"]["residual"] < 1e-4


def test_a_start_leaves_out_far_rows_but_ends_feasible_on_all_of_them(robot):
    """The multi-start's SLSQP carries only the rows near their limit; the point it returns
    meets every row at its samples, and its grid's rows are feasible on the dense grid."""
    from rabbit_pin.solver.dense import dense_check
    from rabbit_pin.solver.starts import local_solve

    form = formulation_for(robot, rp.ClimbProblem())
    z, ok, nit = local_solve(form, start_points(form, 1, 0)[0])
    assert ok and nit > 0
    rows = form.path_rows(z, jac=False)
    G, h, _ = form.linear_path_rows()
    assert rows.values.max() <= 1e-6 and (G @ z - h).max() <= 1e-6
    assert dense_check(form, z, 1e-6).worst <= 1e-6


def test_the_certificate_stays_feasible_and_converges_where_it_starts(robot):
    """trust-constr kept strictly feasible from the multi-start's optimum: it converges (its
    own gtol test) in a few iterations, at the same cost, with no row more violated."""
    from rabbit_pin.solver.dense import dense_check
    from rabbit_pin.solver.rounds import Rounds

    form = formulation_for(robot, rp.ClimbProblem())
    best, _ = multistart(form, start_points(form, 1, 0), 1)
    form.set_grid(best["grid"])
    run = Rounds(form, "trust-constr", "analytic", 2000, None)
    x = run.certify(best["z"])
    assert run.converged and "certified" in run.message
    assert run.iterations <= 40  # 10 measured; the rows x 1000 start took 56-63
    assert abs(form.cost(x) - best["cost"]) <= 1e-6 * best["cost"]
    start = form.path_rows(best["z"], jac=False).values
    end = form.path_rows(x, jac=False).values
    assert np.all(end <= np.maximum(start, 0.0) + 1e-9)
    assert dense_check(form, x, 1e-6).worst <= 1e-6


@pytest.mark.slow  # moved from the fast suite, see docs/testing.md
def test_the_certificate_factorizes_densely_up_to_its_row_threshold(robot, monkeypatch):
    """trust-constr's KKT system: a dense QR for a round of at most DENSE_KKT_ROWS rows, a
    sparse LU above (both scipy's); either way the certificate of the same start converges to
    the same optimum."""
    import rabbit_pin.solver.adapters as adapters
    from rabbit_pin.solver.rounds import Rounds

    form = formulation_for(robot, rp.ClimbProblem())
    best, _ = multistart(form, start_points(form, 1, 0), 1)
    seen, xs = [], []
    minimize = adapters.minimize

    def spy(*args, **kwargs):
        seen.append(kwargs["options"]["sparse_jacobian"])
        return minimize(*args, **kwargs)

    monkeypatch.setattr(adapters, "minimize", spy)
    default = adapters.DENSE_KKT_ROWS
    for threshold in (10**6, 0, default):  # every round dense, every round sparse, default
        monkeypatch.setattr(adapters, "DENSE_KKT_ROWS", threshold)
        form.set_grid(best["grid"])
        run = Rounds(form, "trust-constr", "analytic", 2000, None)
        xs.append(run.certify(best["z"]))
        assert run.converged and "certified" in run.message
    assert seen == [False, True, False]  # the default climb's certificate: 243 rows, dense
    np.testing.assert_allclose(xs[0], xs[1], rtol=0, atol=1e-8)


def test_the_solvers_own_rounds_need_a_single_start(robot):
    with pytest.raises(rp.InvalidArgumentError, match="starts=1"):
        rp.solve(rp.ClimbProblem(), robot, sqp_first=False)
    with pytest.raises(rp.InvalidArgumentError, match="sqp_first"):
        rp.solve(rp.ClimbProblem(), robot, starts=1, sqp_first="no")


def test_no_sqp_first_without_one_start_is_one_line_and_exit_1(tmp_path, capfd):
    code = main(["climb", "--no-sqp-first", "-o", str(tmp_path), "-q", "--no-figures"])
    err = capfd.readouterr().err
    assert code == 1 and "starts=1" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_trust_constr_certifies_the_periodic_step(tmp_path):
    """The periodic step's SLSQP optimum, which the rows x 1000 certificate could not
    certify (it fell back to its rounds), is certified."""
    args = ["climb", "--periodic", "--hip-back", "0.4", "--degree", "6"]
    assert main([*args, "-o", str(tmp_path), "-q", "--no-figures"]) == 0
    sol = rp.Solution.load(tmp_path)
    assert sol.success and "certified" in sol.message
    assert sol.cost == pytest.approx(6123.72, rel=2e-3)


def test_without_fallback_a_failed_start_ends_the_solve(robot):
    """fallback=False (the sweep's refinement): no least-squares start and no rounds after
    the given start fails; a start given as x (not only as coefficients) is accepted. The
    start is the straight line bent 2 rad off, which fails whatever the last digits: from the
    straight line itself SLSQP converges or not by one ulp of the dynamics (grf or tau times
    1 + 2^-52 makes it converge in a48d5cb's code)."""
    form = formulation_for(robot, rp.ClimbProblem())
    far = form.straight_line() + 2.0
    sol = rp.solve(rp.ClimbProblem(), robot, initial=far, starts=1, fallback=False)
    assert not sol.success and "none of the 1 starts converged" in sol.message
    assert len(sol.solver["starts"]) == 1 and sol.solver["rounds"] == []
    best, _ = multistart(form, start_points(form, 1, 0), 1)
    again = rp.solve(rp.ClimbProblem(), robot, initial=best["z"], starts=1, fallback=False)
    assert again.success and again.cost == pytest.approx(best["cost"], rel=1e-6)


@pytest.mark.slow
def test_the_5_percent_clearance_ramp_ends_feasible_at_the_fallbacks_optimum(robot):
    """With a 5 % clearance ramp a start may meet its limits at the 41 samples but dip the
    swing tibia a margin into the stairs between them, and SLSQP's warm re-solve with the
    dense points then fails (start 1 does in 4 of 5 runs perturbed by 1e-12, start 0 at the
    last digit of the kinematics): either way the multi-start ends feasible on the dense grid
    at the least-squares fallback's optimum, solved again on a grown grid when no first pass
    converged."""
    from rabbit_pin.solver.dense import dense_check

    form = formulation_for(robot, rp.ClimbProblem(limits=rp.Limits(clearance_ramp=0.05)))
    best, records = multistart(form, start_points(form, 2, 0), 1)
    first = [r for r in records if not r["retry"]]
    assert len(first) == 2
    assert any(r["retry"] for r in records) == (not any(r["feasible"] for r in first))
    assert best is not None
    form.set_grid(best["grid"])
    assert dense_check(form, best["z"], 1e-6).worst <= 1e-6
    assert best["cost"] == pytest.approx(778.07, rel=5e-3)  # the fallback's optimum


def test_only_starts_whose_re_solve_failed_on_a_grown_grid_are_solved_again(robot, monkeypatch):
    """The retry rule itself, on stand-in starts: when no start converged, a start whose warm
    re-solve failed after its grid grew is solved once more from its own starting point on
    that grid; one that failed on the first grid is not; if any start converged, none is."""
    import rabbit_pin.solver.starts as guess

    form = formulation_for(robot, rp.ClimbProblem())
    n = len(form.grid)
    grown = np.linspace(0.0, form.end, n + 7)
    calls = []

    def stand_in(job):
        _, _, k, z0, grid, _local = job
        calls.append((k, None if grid is None else len(grid)))
        outcome = ("re-solve failed", "failed", "re-solve failed")[k] if grid is None else "done"
        feasible = grid is not None or (k == 2 and converged_third)
        return {"start": k, "cost": 10.0 - k, "violation": 0.0 if feasible else 1.0,
                "feasible": feasible, "iterations": 5, "time": 0.0, "retry": grid is not None,
                "z": z0 + 1.0, "z0": z0, "outcome": outcome,
                "grid": grown if k == 0 else form.grid}  # fmt: skip

    monkeypatch.setattr(guess, "_run_start", stand_in)
    points = [np.full(form.size, float(k)) for k in range(3)]
    converged_third = False
    best, records = multistart(form, points, 1)
    # start 0 grew its grid and failed its re-solve: retried; start 1 failed on the first
    # grid, start 2 failed a re-solve on a grid that did not grow: not retried
    assert calls == [(0, None), (1, None), (2, None), (0, n + 7)]
    assert [(r["start"], r["retry"]) for r in records] == [(0, False), (1, False), (2, False),
                                                           (0, True)]  # fmt: skip
    assert best["start"] == 0 and best["retry"]
    np.testing.assert_array_equal(best["z"], points[0] + 1.0)  # solved from its own start
    calls.clear()
    converged_third = True  # a start converged: nothing is solved again
    best, records = multistart(form, points, 1)
    assert calls == [(0, None), (1, None), (2, None)] and best["start"] == 2


def test_the_exchange_adds_each_runs_ends_and_peak_then_the_whole_run_if_that_fails(
    robot, monkeypatch
):
    """The dense-grid exchange of one start, on a stand-in solve and check: the points of a
    violated run of the dense grid join the grid as the run's ends and peak; only if that
    re-solve fails does the whole run join and the start re-solve once more; a run the first
    re-solve already holds whole is not solved twice."""
    import types

    import rabbit_pin.solver.starts as guess
    from rabbit_pin.limits import Rows
    from rabbit_pin.solver.dense import DenseCheck

    form = formulation_for(robot, rp.ClimbProblem())
    dense = form.dense_grid
    base = set(form.grid)
    grids = []

    def check_with(run):
        values = np.full(len(dense), -1.0)
        values[run] = np.linspace(0.1, 0.5, len(run))[::-1]  # peak at the run's start
        rows = Rows(values, None, np.full(len(dense), "tau_v"), dense, np.ones(len(dense)),
                    np.zeros(len(dense), dtype=int))  # fmt: skip
        none = Rows(np.zeros(0), None, np.zeros(0, str), np.zeros(0), np.zeros(0), np.zeros(0))
        return DenseCheck(float(values.max()), dense[run], rows, none, dense)

    def run_exchange(run, fail_thinned, fail_whole=False):
        checks = [check_with(run), check_with([])]

        def solve(tr, z, kept, maxiter):
            grids.append(set(tr.grid) - base)
            whole = set(dense[run]) <= set(tr.grid)
            ok = len(grids) == 1 or (whole and not fail_whole) or not fail_thinned
            return types.SimpleNamespace(status=0 if ok else 8, x=z + 0.01), 3

        monkeypatch.setattr(guess, "_pruned_solve", solve)
        monkeypatch.setattr(guess, "dense_check", lambda tr, z, tol: checks.pop(0))
        grids.clear()
        return guess._exchange(formulation_for(robot, rp.ClimbProblem()), form.straight_line())

    run = np.arange(101, 108)  # seven dense points, none on the 41-sample grid
    assert not set(dense[run]) & base
    z, outcome, nit = run_exchange(run, fail_thinned=False)
    assert outcome == "converged" and nit == 6
    assert grids[1] == set(dense[[101, 107]])  # ends; the peak is the first point
    z, outcome, nit = run_exchange(run, fail_thinned=True)
    assert outcome == "converged" and nit == 9
    assert grids[1] == set(dense[[101, 107]]) and grids[2] == set(dense[run])
    short = np.arange(101, 103)  # two points: the ends are the whole run
    z, outcome, nit = run_exchange(short, fail_thinned=True, fail_whole=True)
    assert grids[1] == set(dense[short]) and len(grids) == 2  # not solved again
    assert outcome == "re-solve failed" and nit == 6


def test_rows_the_boundary_posture_fixes_are_not_carried(robot):
    """On level ground both knees are straight (at their range's limit) at lift-off and
    touch-down: those joint-range rows are constant, one of them 2e-17 over its limit by
    rounding, an inconsistent linearization on which SLSQP failed from every start. The
    optimizer does not carry them (nor the clearance rows there)."""
    from rabbit_pin.limits import near_rows

    form = formulation_for(robot, rp.stair_problem(robot, rise=0.0))
    z = form.straight_line()
    G, h, info = form.linear_path_rows()
    ends = (info.point == 0.0) | (info.point == form.end)
    const = ends & (info.kind == "joint_range") & ~np.any(G, axis=1)
    assert const.any() and (G @ z - h)[const].max() > -1e-12  # at the limit
    rows = form.path_rows(z, jac=False)
    mask, lmask = near_rows(form, rows, G @ z - h, info, set())
    assert not lmask[const].any() and lmask[~ends].any()
    rends = (rows.point == 0.0) | (rows.point == form.end)
    assert not mask[rends & np.isin(rows.kind, ("clearance", "joint_range"))].any()


@pytest.mark.slow
def test_the_level_walk_is_solved_by_the_multistart(robot):
    """The level step: the multi-start's SLSQP converges (before: it failed from every start,
    and trust-constr's rounds reached 572.71 or 574.20 depending on the CPU)."""
    sol = rp.solve(rp.stair_problem(robot, rise=0.0), robot)
    assert sol.success and "multi-start" in sol.message
    assert sol.cost == pytest.approx(571.837, rel=1e-4)


def test_the_early_certificate_is_the_certificate_the_solve_would_make(robot):
    """The first feasible start is certified while the others run: the same trust-constr
    computation as :meth:`Rounds.certify` afterwards (x, iterations, records, message)."""
    from rabbit_pin.solver.driver import _EarlyCertificate, _found_by_multistart
    from rabbit_pin.solver.outcome import dense_report
    from rabbit_pin.solver.rounds import Rounds

    form = formulation_for(robot, rp.ClimbProblem())
    best, _ = multistart(form, start_points(form, 1, 0), 1)
    early = _EarlyCertificate(form, "trust-constr", "analytic", 2000)
    early(best, 2)
    assert early.result(best) is not None
    assert early.result({**best, "start": best["start"] + 1}) is None  # another start
    assert early.result({**best, "retry": True}) is None  # a start solved again
    form.set_grid(best["grid"])
    run = Rounds(form, "trust-constr", "analytic", 2000, None)
    _found_by_multistart(run, best, 2)
    x = run.certify(best["z"])
    np.testing.assert_array_equal(early.result(best), x)
    np.testing.assert_array_equal(early.grid, form.grid)
    assert early.run.iterations == run.iterations > best["iterations"]
    assert early.run.message == run.message and "start 0 of 2" in run.message
    assert [h["cost"] for h in early.run.history] == [h["cost"] for h in run.history]
    s, idd, met = early.report(x)  # the dense-grid report, computed early too
    s2, idd2, met2 = dense_report(form, x)
    np.testing.assert_array_equal(idd.tau, idd2.tau)
    assert met == met2
    assert early.report(x + 1e-9) is None


def test_a_solve_is_the_same_whether_or_not_it_certified_early(robot):
    """Two workers (the first start certified while the second runs) against one (certified
    after both): the same optimum, counts and message; progress sees every iteration."""
    seen = []
    two = rp.solve(workers=2, progress=seen.append)
    one = rp.solve(workers=1)
    assert two.success and one.success
    assert not one.solver["certified_early"]
    np.testing.assert_array_equal(two.q, one.q)
    np.testing.assert_array_equal(two.u, one.u)
    assert two.metrics == one.metrics
    assert (two.iterations, two.message) == (one.iterations, one.message)
    assert len(seen) == len(two.history) > 0


def test_a_descent_starts_from_its_own_bent_lines_and_reaches_its_best_optimum(robot):
    """Descents bend the swing hip forward (the climb's starts all failed there, and the
    least-squares fallback found the optimum in 4.6 s): the first descent start alone reaches
    the README descent's best known optimum (the fallback's, 964.535) and is feasible on the
    dense grid."""
    from rabbit_pin.solver.starts import BENT_STARTS, DESCENT_STARTS, bent_starts

    down = formulation_for(robot, rp.stair_problem(robot, rise=-0.2))
    assert bent_starts(down) == DESCENT_STARTS
    for rise in (0.0, 0.2):
        level_or_up = formulation_for(robot, rp.stair_problem(robot, rise=rise))
        assert bent_starts(level_or_up) == BENT_STARTS
    best, records = multistart(down, start_points(down, 1, 0), 1)
    assert best is not None and best["start"] == 0 and records[0]["feasible"]
    assert best["cost"] == pytest.approx(964.535, abs=5e-3)


def test_slsqp_stops_once_its_cost_settled_within_the_feasibility_tolerance():
    """SLSQP's own test asks the sum of the violations below ftol (1e-9); the multi-start
    stops it once the cost has settled over two iterations and every carried row (equalities
    by their absolute value) is within FEASIBILITY_TOL, and not before."""
    from rabbit_pin.solution import FEASIBILITY_TOL
    from rabbit_pin.solver.starts import SETTLED_COST, _settled

    rows = {"ineq": np.array([-1.0, -0.5 * FEASIBILITY_TOL]), "eq": np.array([0.0])}
    cons = [{"type": t, "fun": lambda y, t=t: -rows[t] if t == "ineq" else rows[t]}
            for t in ("ineq", "eq")]  # fmt: skip
    costs = iter([10.0, 5.0, 5.0, 5.0 * (1 + 0.1 * SETTLED_COST), 5.0])
    stop = _settled(lambda y: next(costs), cons)
    y = np.zeros(2)
    stop(y)
    stop(y)
    stop(y)  # 10 -> 5 -> 5: not settled over two iterations yet
    with pytest.raises(StopIteration):
        stop(y)  # 5 -> 5 -> 5 (1 + 1e-8): settled, rows within the tolerance
    # a row over the tolerance, or an equality residual: never stopped
    for key, value in (("ineq", np.array([2.0 * FEASIBILITY_TOL])), ("eq", np.array([-2e-6]))):
        saved = rows[key]
        rows[key] = value
        stop = _settled(lambda y: 5.0, cons)
        for _ in range(5):
            stop(y)
        rows[key] = saved


def _pid(job):
    import os

    return {"feasible": False, "pid": os.getpid()}


def test_a_forked_pool_is_shut_down_whole_by_the_next_one():
    """forked_map leaves its pool idle, never half shut down (``shutdown(wait=False)`` was,
    and a process exiting then sometimes printed ``OSError: [Errno 9] Bad file descriptor``
    from concurrent.futures' exit hook): its workers are alive after the call, and joined
    (gone, not zombies) once the next call's workers have started."""
    import os
    import time

    from rabbit_pin.processes import forked_map

    first = {r["pid"] for r in forked_map(_pid, [0, 1], 2)}
    assert os.getpid() not in first
    time.sleep(0.5)  # a pool shutting down on its own would be gone by now
    for pid in first:
        os.kill(pid, 0)  # alive, idle
    second = {r["pid"] for r in forked_map(_pid, [0, 1], 2)}
    assert not first & second
    for pid in first:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


@pytest.mark.slow  # moved from the fast suite, see docs/testing.md
def test_a_process_that_solved_several_times_exits_cleanly():
    """A user's script of several solves exits with nothing on stderr (see above)."""
    import subprocess
    import sys

    code = (
        "import rabbit_pin as rp\n"
        "robot = rp.load_rabbit()\n"
        "for _ in range(5):\n"
        "    assert rp.solve(robot=robot, workers=2).success\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0
    assert done.stderr == ""
