"""Free ends (issue #25): the boundary posture, the foot offset and the duration as decision
variables, in both formulations. Derivatives against finite differences, the rows against
independent routes (the robot's own kinematics and impact), the stairs moved by the offset,
the CLI's refusals; the solves that reach the targets are marked slow."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import fd

import rabbit_pin as rp
from rabbit_pin.cli import main
from rabbit_pin.formulations import FreeTimePolynomial, PhaseFormulation, formulation_for
from rabbit_pin.model.impact import impact_jacobian

#: Small grids keep the finite differences fast; the rows' layout does not depend on them.
SMALL = {"samples": 7, "dense_factor": 2}
CASES = {
    "periodic posture": dict(periodic=True, degree=6, hip_back=0.4, free_posture=True),
    "periodic posture + T": dict(
        periodic=True, degree=5, hip_back=0.4, free_posture=True, free_duration=(0.35, 0.8)
    ),
    "posture, not periodic": dict(free_posture=True),
    "T alone": dict(free_duration=(0.4, 0.6)),
    "descent posture": dict(rise=-0.15, free_posture=True),
    "exact posture": dict(zero_dynamics="exact", degree=5, hip_back=0.4, free_posture=True),
    "exact posture + T + push": dict(
        zero_dynamics="exact",
        degree=5,
        hip_back=0.4,
        free_posture=True,
        free_duration=(0.35, 0.8),
        push=0.3,
    ),
    "exact T alone": dict(zero_dynamics="exact", degree=5, hip_back=0.4, free_duration=(0.4, 0.7)),
}


def _form(robot, name, torso=None):
    kw = dict(CASES[name])
    if torso is not None:
        kw["limits"] = rp.Limits(torso=torso)
    return formulation_for(robot, rp.stair_problem(robot, **kw, **SMALL))


def _point(form, seed=0):
    """A start perturbed off the posture rule, the foot off the middle of its tread."""
    x = form.straight_line(1.2) if isinstance(form, PhaseFormulation) else form.straight_line()
    x = x + 0.02 * np.random.default_rng(seed).standard_normal(x.shape)
    if form.ends.offset is not None:
        x[form.ends.offset] = 0.05
    return x


def _relative(a, b):
    return np.abs(a - b).max() / max(np.abs(b).max(), 1.0)


@pytest.mark.parametrize("name", list(CASES))
def test_every_derivative_of_free_ends_against_finite_differences(robot, name):
    """The path rows (limit table, local affine rows, body and clearance rows with the foot
    offset), the cost and the step rows (foot placement, periodicity and impact with the
    moving impact map, the phase's span and duration bounds): analytic = central differences
    to 1e-7 relative."""
    form = _form(robot, name, torso=(-1.5, 1.5))
    x = _point(form)
    rows = form.path_rows(x)
    assert _relative(rows.jacobian, fd(lambda z: form.path_rows(z, jac=False).values, x)) < 1e-7
    g = form.cost(x, gradient=True)[1]
    assert _relative(g, fd(lambda z: np.array([form.cost(z)]), x)[0]) < 1e-7
    for which in ("equalities", "inequalities"):
        got = getattr(form, which)(x)
        if got is None or not len(got[0]):
            continue
        num = fd(lambda z, w=which: getattr(form, w)(z, jac=False)[0], x)
        assert _relative(got[1], num) < 1e-7, which


def test_the_foot_offset_moves_the_stairs_in_the_rows(robot):
    """The rows at foot offset d (a decision variable) equal the rows of the same motion
    against a problem whose stairs stand at d (``Stairs(foot_offset=d)``), and the offset is a
    column of their Jacobian."""
    import dataclasses

    form = _form(robot, "periodic posture")
    x = _point(form)
    moved = form.problem.with_(stairs=rp.Stairs(0.4, 0.2, foot_offset=0.05))
    s = dataclasses.replace(form.samples(x), foot_offset=None, doffset_dx=None)
    dyn = rp.motion.Dynamics.along(robot, "left", s, False)
    theirs = rp.limits.path_rows(robot, moved, s, dyn, form.path_kinds, False)
    np.testing.assert_allclose(form.path_rows(x, jac=False).values, theirs.values, atol=1e-12)
    assert np.abs(form.path_rows(x).jacobian[:, form.ends.offset]).max() > 1.0


def test_stairs_foot_offset_shifts_every_geometry():
    """Stairs(foot_offset=d): tread boxes, nosings, profile and the exact distance are those of
    the centred stairs moved by -d in x."""
    a, b = rp.Stairs(0.4, 0.2), rp.Stairs(0.4, 0.2, foot_offset=0.07)
    p = np.random.default_rng(1).uniform(-1.0, 1.0, (200, 2))
    shift = np.array([0.07, 0.0])
    np.testing.assert_allclose(b.distance(p - shift), a.distance(p), atol=1e-12)
    np.testing.assert_allclose(b.segment_clearance(p[:100] - shift, p[100:] - shift),
                               a.segment_clearance(p[:100], p[100:]), atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(b.nosings()[0], a.nosings()[0] - shift)
    np.testing.assert_allclose(b.profile(), a.profile() - shift)
    with pytest.raises(rp.InvalidArgumentError, match="foot_offset"):
        rp.Stairs(0.4, 0.2, foot_offset=0.2)


@pytest.mark.parametrize("name", ["periodic posture", "posture, not periodic"])
def test_foot_rows_are_the_swing_foot_against_its_tread(robot, name):
    """The foot-placement equalities are the swing foot's position (robot.points) minus its
    target: (w, h) at touch-down for a periodic step; heights -h, +h otherwise."""
    form = _form(robot, name)
    x = _point(form)
    (eq, _), (ineq, _) = form.ends.rows(x, form.samples(x, np.array([0.0, form.end]), True))
    q0, qT = form.ends.q_start(x), form.ends.q_end(x)
    foot0 = robot.points(q0, "left")["swing_foot"]
    footT = robot.points(qT, "left")["swing_foot"]
    if form.problem.periodic:
        np.testing.assert_allclose(eq[:2], footT - [0.4, 0.2], atol=1e-12)
        np.testing.assert_allclose(q0, robot.relabel(qT, "left"), atol=1e-12)
    else:
        np.testing.assert_allclose(eq, [foot0[1] + 0.2, footT[1] - 0.2], atol=1e-12)
        xs = foot0[0] + 0.05  # the offset: the treads move by -0.05
        np.testing.assert_allclose(ineq[:2] * 0.4, [-0.55 - xs, xs + 0.25], atol=1e-12)


def test_periodicity_rows_are_the_robot_impact_with_a_free_posture(robot):
    """dq(0) - impact(q(T), dq(T)).dq and the impact's rows at a random x, against
    robot.impact at the motion's own touch-down state (an independent route)."""
    form = _form(robot, "periodic posture")
    x = _point(form, seed=3)
    e = form.samples(x, np.array([0.0, form.end]), True)
    imp = robot.impact(e.q[1], e.dq[1], "left")
    (eq, _), (ineq, _) = form.ends.rows(x, e)
    np.testing.assert_allclose(eq[2:], e.dq[0] - imp.dq, atol=1e-10)
    m = robot.total_mass
    np.testing.assert_allclose(ineq[0], 1e-3 / m - imp.impulse[1] / m, atol=1e-12)


@pytest.mark.parametrize("stance", ["left", "right"])
def test_impact_jacobian_against_finite_differences(robot, lopsided, stance):
    """d dq+/dq-, d impulse/dq-, d lift-off velocity/dq- (analytic) against central
    differences of robot.impact, for RABBIT and the lopsided robot, both stances."""
    rng = np.random.default_rng(7)
    for biped in (robot, lopsided):
        q = np.array(rp.problem.TABLE2_END) + 0.1 * rng.standard_normal(5)
        dq = rng.standard_normal(5)
        ij = impact_jacobian(biped, q, dq, stance)
        for attr, got in (
            ("dq", ij.dq_plus_dq),
            ("impulse", ij.impulse_dq),
            ("liftoff_velocity", ij.liftoff_dq),
        ):
            num = fd(lambda z, a=attr, b=biped, v=dq: getattr(b.impact(z, v, stance), a), q)
            assert _relative(got, num) < 1e-7, attr
        L = fd(lambda v, b=biped, z=q: b.impact(z, v, stance).dq, dq)
        np.testing.assert_allclose(ij.L, L, atol=1e-7)


def test_solved_problem_carries_the_optimum_and_round_trips(robot, tmp_path):
    """Solution.problem holds the free ends' values (postures, offset, T), and solution.json
    saves and loads them with what was free."""
    form = _form(robot, "periodic posture + T")
    x = _point(form)
    p = form.solved_problem(x)
    assert p.duration == x[form.ends.duration] and p.stairs.foot_offset == 0.05
    np.testing.assert_allclose(p.q_start, form.ends.q_start(x))
    back = rp.ClimbProblem.from_dict(p.to_dict())
    assert back == p and back.free_posture and back.free_duration == (0.35, 0.8)
    assert "free_posture" not in rp.ClimbProblem().to_dict()  # files as before by default


def test_torso_range_rows_and_metric(robot):
    """limits.torso adds linear rows on phi3 = q1 - q2 - q3 (kind "torso") and the metric
    torso_lean_range with its violation."""
    form = _form(robot, "periodic posture", torso=(-0.35, 0.35))
    assert isinstance(form, FreeTimePolynomial)
    G, h, info = form.linear_path_rows()
    torso = info.kind == "torso"
    assert torso.sum() == 2 * len(form.grid)
    x = _point(form)
    s = form.samples(x)
    lean = s.q @ np.array([1.0, -1.0, -1.0, 0.0, 0.0])
    np.testing.assert_allclose((G @ x - h)[torso][: len(lean)] * 0.7, lean - 0.35, atol=1e-12)
    sol_metrics = rp.solution.metrics(robot, form.problem, s.t, s.q, s.dq, s.ddq)
    assert sol_metrics["torso_lean_range"] == pytest.approx([lean.min(), lean.max()])
    assert sol_metrics["violations"]["torso"] == pytest.approx(max(0.0, lean.max() - 0.35))


@pytest.mark.parametrize(
    "args, message",
    [
        (["--torso-range", "0.3:0.3"], "expected LO < HI"),
        (["--torso-range", "0.3:-0.3"], "expected LO < HI"),
        (["--torso-range", "0.3"], "expected LO:HI"),
        (["--free-duration", "0.8:0.35"], "expected LO < HI"),
        (["--free-duration", "0:0.5"], "free_duration"),
        (["--free-posture", "--foot-margin", "0.3"], "foot_margin"),
        (["--periodic", "--speed-target", "1", "--duration", "0.5"], "speed_target"),
        (["--speed-target", "1"], "periodic"),
    ],
)
def test_cli_refuses_bad_free_options_in_one_line(args, message, tmp_path, capsys):
    code = main(["climb", "-o", str(tmp_path / "out"), "-q", *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and message in err[0], err
    assert "Traceback" not in err[0] and not (tmp_path / "out").exists()


def test_speed_target_sets_the_duration(robot):
    p = rp.stair_problem(robot, periodic=True, hip_back=0.4, speed_target=0.5)
    assert p.duration == pytest.approx(np.hypot(0.4, 0.2) / 0.5)


def test_free_starts_are_deterministic_and_cover_the_posture_rules(robot):
    """The multi-start over postures: the problem's posture first, then the rules'; the same
    points on every call (no dependence on workers or state)."""
    from rabbit_pin.solver.starts import start_points

    form = _form(robot, "periodic posture")
    a, b = start_points(form, 6, 0), start_points(form, 6, 0)
    assert all(np.array_equal(u, v) for u, v in zip(a, b, strict=True))
    postures = {tuple(np.round(form.ends.q_start(z), 6)) for z in a}
    assert len(postures) > 1
    np.testing.assert_allclose(form.ends.q_start(a[0]), form.problem.q_start)


def test_the_report_shows_the_optimized_posture_and_the_lean():
    """The stick diagram's title names the torso's lean and, for a free posture, q(0) and the
    feet's place on their treads; a fixed posture's title names only the lean."""
    from types import SimpleNamespace

    from rabbit_pin.report.figures import stick_title

    free = rp.ClimbProblem(
        q_start=rp.problem.TABLE2_START, q_end=rp.problem.TABLE2_END, free_posture=True,
        stairs=rp.Stairs(0.4, 0.2, foot_offset=-0.1),
    )  # fmt: skip
    sol = SimpleNamespace(problem=free, metrics={"torso_lean_range": [0.1, 0.9]})
    title = stick_title(sol)
    assert "torso lean 0.100 to 0.900 rad" in title and "q(0) = (0.262, 1.314" in title
    assert "-0.100 m from their treads' middles" in title
    fixed = SimpleNamespace(problem=rp.ClimbProblem(), metrics={"torso_lean_range": [0.1, 0.9]})
    assert "q(0)" not in stick_title(fixed)


@pytest.mark.slow
def test_free_periodic_optimum_its_foot_its_impact_and_the_workers(robot):
    """A free-posture periodic step (degree 4, two starts): feasible on the dense grid, the
    swing foot at (w, h) at touch-down to 1e-9, periodic through the impact, q(0) the relabeled
    q(T), cheaper than the rule's posture, and the same optimum on one worker and on two."""
    p = rp.stair_problem(robot, periodic=True, hip_back=0.4, free_posture=True)
    one = rp.solve(p, robot, starts=2, workers=1)
    two = rp.solve(p, robot, starts=2, workers=2)
    assert one.success, one.message
    assert one.cost == two.cost
    np.testing.assert_array_equal(one.coefficients, two.coefficients)
    foot = robot.points(one.q[-1], "left")["swing_foot"]
    np.testing.assert_allclose(foot, [0.4, 0.2], atol=1e-9)
    np.testing.assert_allclose(one.q[0], robot.relabel(one.q[-1], "left"), atol=1e-9)
    assert one.metrics["periodicity_residual"] < 1e-6
    rule = rp.solve(rp.stair_problem(robot, periodic=True, hip_back=0.4), robot)
    assert one.cost < rule.cost


@pytest.mark.slow
def test_a_torso_range_holds_on_the_dense_grid(robot):
    """With limits.torso, the solved step's torso stays within the range at every dense sample
    (its metric and the saved q)."""
    lim = rp.limits_for(robot, torso=(-0.35, 0.35))
    p = rp.stair_problem(
        robot, periodic=True, hip_back=0.4, free_posture=True, limits=lim, degree=6
    )
    sol = rp.solve(p, robot, starts=4)
    assert sol.success, sol.message
    lean = sol.q @ np.array([1.0, -1.0, -1.0, 0.0, 0.0])
    assert lean.min() >= -0.35 - 1e-6 and lean.max() <= 0.35 + 1e-6
    # the verdict's own tolerance is 1e-6 rad; the excess is rounding (seen: 9e-15)
    assert sol.metrics["violations"]["torso"] <= 1e-9
