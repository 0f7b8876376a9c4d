"""The limit table (``rabbit_pin.limits``): rows against the quantities they bound."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from helpers import outside_box_distance, rest_samples

import rabbit_pin as rp
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.limits import joint_ranges, required_clearance
from rabbit_pin.solver.dense import dense_check


@pytest.fixture(scope="module")
def tr(robot):
    return TimePolynomial(robot, rp.ClimbProblem())


def test_linear_rows_are_the_speed_and_joint_limits(tr):
    z = tr.param.straight_line() + 0.3
    q, dq, _ = tr.param.sample(z, tr.grid_basis)
    lin = tr.linear_values(z)
    speed = lin.values[lin.kind == "speed"] * 10.0 + 10.0
    assert speed.max() == pytest.approx(np.abs(dq).max())


def test_torque_rows_are_both_bounds_of_every_motor(robot, ref):
    """At each sample, the torque rows are (u_i - U)/U and (-u_i - U)/U of the independent
    model's torques: the upper and the lower bound of all four motors."""
    problem = rp.ClimbProblem(limits=rp.Limits(torque=80.0))
    tr = TimePolynomial(robot, problem)
    z = tr.param.straight_line() + 0.05 * np.random.default_rng(6).normal(size=tr.size)
    rows = tr.path_rows(z)
    torque = rows.select(rows.kind == "torque")
    q, dq, ddq = tr.param.sample(z, tr.grid_basis)
    u = ref.inverse_dynamics_batch(q, dq, ddq)[0][:, 1:]
    n = len(tr.grid)
    assert len(torque.values) == n * 8
    got = torque.values.reshape(n, 8)
    np.testing.assert_allclose(got[:, :4], (u - 80.0) / 80.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got[:, 4:], (-u - 80.0) / 80.0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(torque.point, np.repeat(tr.grid, 8))
    assert np.all(torque.scale == 80.0)
    # the straight line needs -123 N m: only lower-bound rows are violated
    assert got[:, 4:].max() > 0.0 and got[:, :4].max() < 0.0
    # the dense check sees the same violation, in the same rows
    check = dense_check(tr, z, 1e-6)
    assert check.worst >= got.max() - 1e-12


def test_clearance_ramp(robot):
    """The required clearance: 0 at lift-off and touch-down, the full margin after
    clearance_ramp * T, linear in between, symmetric."""
    p = rp.ClimbProblem(limits=rp.Limits(clearance=0.02, clearance_ramp=0.2))
    T = p.duration
    t = np.array([0.0, 0.05, 0.1, 0.2, 0.25, 0.4, 0.45, 0.5])
    np.testing.assert_allclose(
        required_clearance(p, t, T), [0.0, 0.01, 0.02, 0.02, 0.02, 0.02, 0.01, 0.0], atol=1e-15
    )


# ---------------------------------------------------------------------- every row, by kind
def _limited(robot, **kw):
    """A time polynomial with limits of distinct sizes and a perturbed straight line."""
    lim = rp.Limits(torque=80.0, mu=0.6, normal_force=7.0, tau_v=3.0, clearance=0.03, **kw)
    tr = TimePolynomial(robot, rp.ClimbProblem(limits=lim, samples=9))
    z = tr.param.straight_line() + 0.05 * np.random.default_rng(11).normal(size=tr.size)
    return tr, z


def _joint_range_rows(robot, ranges, q, stance, knee):
    """The joint-range rows (upper, lower per range) of configurations q, normalized by the
    range's width, from the paper's knee angles (range ``knee``) and, for every other joint,
    Pinocchio's joint angle in the configuration against the URDF limits; and the widths."""
    config = robot.configuration(q, stance)
    want, widths = [], []
    for *_, name in ranges:
        if name in ("q2", "q5"):
            angle, (lo, hi) = q[:, int(name[1]) - 1], knee
        else:
            angle = config[:, robot.model.idx_qs[robot.model.getJointId(name)]]
            lo, hi = robot.joint_limits[name].lower, robot.joint_limits[name].upper
        want += [(angle - hi) / (hi - lo), (lo - angle) / (hi - lo)]
        widths += [hi - lo, hi - lo]
    return want, widths


def test_each_path_row_is_its_limit_normalized(robot, ref):
    """Friction, normal force, tau_v and clearance rows against the independent model's ground
    force, tau_v and tibia points and the stairs' own distances: value, scale, sample and slot
    of each row, sample by sample."""
    tr, z = _limited(robot)
    p = tr.problem
    rows = tr.path_rows(z)
    q, dq, ddq = tr.param.sample(z, tr.grid_basis)
    tau, grf = ref.inverse_dynamics_batch(q, dq, ddq)
    fx, fz, W, n = grf[:, 0], grf[:, 1], robot.total_mass * 9.81, len(tr.grid)
    per = len(rows.values) // n
    np.testing.assert_allclose(rows.point, np.repeat(tr.grid, per))
    np.testing.assert_array_equal(rows.slot, np.tile(np.arange(per), n))
    assert rows.slot.dtype.kind == "i"  # slots are keys (point, slot) across grids

    def kind(k):
        sel = rows.kind.reshape(n, per) == k
        return rows.values.reshape(n, per)[sel].reshape(n, -1), rows.scale[rows.kind == k]

    got, scale = kind("friction")
    np.testing.assert_allclose(got, np.stack(((fx - 0.6 * fz) / W, (-fx - 0.6 * fz) / W), 1),
                               atol=1e-9)  # fmt: skip
    assert np.all(scale == W)
    got, scale = kind("normal")
    np.testing.assert_allclose(got[:, 0], (7.0 - fz) / W, atol=1e-9)
    assert np.all(scale == W)
    got, scale = kind("tau_v")
    np.testing.assert_allclose(got, np.stack((tau[:, 0] - 3.0, -tau[:, 0] - 3.0), 1), atol=1e-8)
    assert np.all(scale == 1.0)
    got, scale = kind("clearance")
    assert np.all(scale == 0.03)
    need = required_clearance(p, tr.grid, p.duration)
    inner = (tr.grid > 0.0) & (tr.grid < p.duration)
    pts = [ref.points(qi) for qi in q]
    foot = np.array([x["swing_foot"] for x in pts])
    knee = np.array([x["swing_knee"] for x in pts])
    want = []
    for f in (0.0, 0.25, 0.5, 0.75, 1.0):  # each tibia point against each tread box
        want.append(need[:, None] - p.stairs.box_distances(foot + f * (knee - foot))[0])
    want.append(need[:, None] - p.stairs.nosing_distances(foot, knee)[0])
    want = np.concatenate(want, axis=1) / 0.03
    want[~inner] = -1.0  # inactive at lift-off and touch-down
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_path_row_jacobian_of_every_kind_against_finite_differences(robot):
    """The Jacobian of every nonlinear row (torque, friction, normal, tau_v, clearance, body)
    against central differences of the rows themselves."""
    tr, z = _limited(robot)
    rows = tr.path_rows(z)
    h = 1e-6
    num = np.empty_like(rows.jacobian)
    for i in range(tr.size):
        e = np.zeros(tr.size)
        e[i] = h
        num[:, i] = tr.path_rows(z + e, jac=False).values - tr.path_rows(z - e, jac=False).values
        num[:, i] /= 2 * h
    for k in np.unique(rows.kind):
        sel = rows.kind == k
        err = np.abs(num[sel] - rows.jacobian[sel]).max()
        assert err <= 1e-6 * max(1.0, np.abs(num[sel]).max()), (k, err)
    assert {"torque", "friction", "normal", "tau_v", "clearance"} <= set(rows.kind)


def test_linear_rows_are_every_speed_and_joint_range(robot):
    """Speed rows (+-dq_k - v)/v and joint-range rows (angle - upper)/width and
    (lower - angle)/width of every hip and knee (angles from Pinocchio's configuration) and of
    the paper's knee flexions q2, q5, at every sample, one block of samples per row."""
    tr, z = _limited(robot, speed=9.0, knee=(0.1, 1.9))
    p = tr.problem
    q, dq, _ = tr.param.sample(z, tr.grid_basis)
    lin = tr.linear_values(z)
    n = len(tr.grid)
    blocks = lin.values.reshape(-1, n)
    np.testing.assert_allclose(lin.point, np.tile(tr.grid, len(blocks)))
    np.testing.assert_array_equal(lin.slot, np.repeat(np.arange(len(blocks)), n))
    kinds = lin.kind.reshape(-1, n)[:, 0]
    speed = blocks[kinds == "speed"]
    want = np.concatenate([[(s * dq[:, k] - 9.0) / 9.0 for s in (1.0, -1.0)] for k in range(5)])
    np.testing.assert_allclose(speed, want, atol=1e-12)
    assert np.all(lin.scale[lin.kind == "speed"] == 9.0)
    ranges = joint_ranges(robot, p)
    names = [name for *_, name in ranges]
    want, widths = _joint_range_rows(robot, ranges, q, p.stance, (0.1, 1.9))
    legs = [robot.legs[leg] for leg in ("left", "right")]
    joints = {j for leg in legs for j in (leg.hip_joint, leg.knee_joint)}
    assert set(names) == joints | {"q2", "q5"} and len(names) == 6
    np.testing.assert_allclose(blocks[kinds == "joint_range"], want, atol=1e-9)
    np.testing.assert_allclose(lin.scale[lin.kind == "joint_range"], np.repeat(widths, n))


def test_dense_check_reports_the_worst_row_and_where_rows_exceed_the_exchange_share(robot):
    """dense_check on the dense grid: the largest row value over the nonlinear and the linear
    rows, the points where some row exceeds 0.1 tol, and each point's worst."""
    tr, z = _limited(robot, speed=9.0)
    rows = tr.path_rows(z, tr.dense_grid, jac=False)
    lin = tr.linear_values(z, tr.dense_grid)
    both = np.concatenate((rows.values, lin.values))
    where = np.concatenate((rows.point, lin.point))
    tol = 10.0 * np.median([both[where == t].max() for t in tr.dense_grid])  # half exceed 0.1 tol
    assert tol > 0.0
    check = dense_check(tr, z, tol)
    assert check.worst == both.max()
    np.testing.assert_array_equal(check.bad_points, np.unique(where[both > 0.1 * tol]))
    assert 0 < len(check.bad_points) < len(tr.dense_grid)  # some points, not all
    for t in tr.dense_grid[::7]:
        assert check.worst_at(t) == both[where == t].max()
    assert check.worst_at(-1.0) == -np.inf
    # the runs of consecutive bad points of the dense grid: each one's ends and worst point
    np.testing.assert_array_equal(check.grid, tr.dense_grid)
    bad = np.isin(tr.dense_grid, check.bad_points)
    want, i = [], 0
    while i < len(bad):
        if bad[i]:
            j = i
            while j + 1 < len(bad) and bad[j + 1]:
                j += 1
            run = tr.dense_grid[i : j + 1]
            peak = run[int(np.argmax([both[where == t].max() for t in run]))]
            want += [run[0], run[-1], peak]
            i = j
        i += 1
    np.testing.assert_array_equal(check.run_points(), np.unique(want))


def test_run_points_are_each_runs_ends_and_peak():
    """DenseCheck.run_points: of each run of consecutive bad dense points, its first, its
    last and its worst point (over the nonlinear and the linear rows), sorted and unique; a
    run of one or two points gives those points; good points never appear."""
    from rabbit_pin.limits import Rows
    from rabbit_pin.solver.dense import DenseCheck

    grid = np.linspace(0.0, 1.0, 21)
    # two nonlinear rows per point and one linear row; runs at 2-7, 10, 14-15, 19-20
    a = np.full(21, -1.0)
    b = np.full(21, -1.0)
    lin = np.full(21, -1.0)
    a[2:8] = [0.1, 0.2, 0.3, 0.2, 0.1, 0.05]
    b[4] = 0.9  # the first run's peak is in the second row, at point 4
    lin[10] = 0.4
    a[14:16] = [0.2, 0.1]
    lin[19:21] = [0.3, 0.6]  # a run at the end, peaked at its last point
    rows = Rows(
        np.column_stack((a, b)).ravel(),
        None,
        np.full(42, "tau_v"),
        np.repeat(grid, 2),
        np.ones(42),
        np.tile([0, 1], 21),
    )
    linear = Rows(lin, None, np.full(21, "speed"), grid, np.ones(21), np.zeros(21, dtype=int))
    bad = grid[np.maximum(np.maximum(a, b), lin) > 0.0]
    check = DenseCheck(0.9, bad, rows, linear, grid)
    np.testing.assert_array_equal(check.run_points(), grid[[2, 4, 7, 10, 14, 15, 19, 20]])
    # a peak inside a run of its linear row
    lin[5] = 2.0
    check = DenseCheck(2.0, bad, rows, linear, grid)
    np.testing.assert_array_equal(check.run_points(), grid[[2, 5, 7, 10, 14, 15, 19, 20]])
    empty = DenseCheck(-1.0, grid[:0], rows, linear, grid)
    assert len(empty.run_points()) == 0


def test_clearance_rows_follow_the_phase_formulations_moving_times(robot):
    """In the phase formulation t and T depend on x, so the required clearance does too
    (where its ramp is not clipped): the clearance rows' Jacobian against central
    differences, with samples inside the ramps on both ends."""
    from rabbit_pin.formulations import PhaseFormulation

    p = rp.stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4, degree=6, periodic=True)
    slow_ramp = dataclasses.replace(p.limits, clearance_ramp=0.3)
    tr = PhaseFormulation(robot, p.with_(zero_dynamics="exact", limits=slow_ramp))
    s = np.arange(1, tr.degree) / tr.degree
    inner = tr.qa_start[:, None] + (tr.qa_end - tr.qa_start)[:, None] * s
    inner[3] += 0.6 * np.sin(np.pi * s)
    x = np.concatenate((inner.ravel(), [3.0]))
    pts = np.linspace(0.0, 1.0, 11)
    rows = tr.path_rows(x, pts)
    clear = rows.kind == "clearance"
    h = 1e-6
    num = np.stack(
        [
            (tr.path_rows(x + h * e, pts, jac=False).values - tr.path_rows(x - h * e, pts,
             jac=False).values)[clear] / (2 * h)
            for e in np.eye(len(x))
        ],
        -1,
    )  # fmt: skip
    np.testing.assert_allclose(rows.jacobian[clear], num, rtol=0, atol=1e-5 * np.abs(num).max())
    t = rows.point[clear]  # phase points; the ramp covers the first and last 30 % of the time
    assert np.abs(rows.jacobian[clear][(t > 0.0) & (t < 0.25)]).max() > 0.0


def test_rows_select_and_concatenate_keep_every_field(robot):
    """Rows.select keeps each field's rows of the mask (values, Jacobian, kind, point, scale,
    slot); Rows.concatenate stacks them, and has no Jacobian if a part has none."""
    from rabbit_pin.limits import Rows

    tr, z = _limited(robot)
    rows = tr.path_rows(z)
    mask = rows.kind == "friction"
    sel = rows.select(mask)
    for name in ("values", "jacobian", "kind", "point", "scale", "slot"):
        np.testing.assert_array_equal(getattr(sel, name), getattr(rows, name)[mask])
    assert tr.path_rows(z, jac=False).select(mask).jacobian is None
    both = Rows.concatenate([sel, rows.select(~mask)])
    for name in ("values", "jacobian", "kind", "point", "scale", "slot"):
        want = np.concatenate((getattr(rows, name)[mask], getattr(rows, name)[~mask]))
        np.testing.assert_array_equal(getattr(both, name), want)
    assert Rows.concatenate([sel, tr.path_rows(z, jac=False)]).jacobian is None


def test_dense_check_counts_the_linear_rows_on_the_dense_grid(robot):
    """With a speed limit the step exceeds, the linear rows decide where the dense check
    exchanges points; both kinds of rows are evaluated on the dense grid. A formulation with
    no linear rows (the phase one) is checked on its nonlinear rows alone."""
    from rabbit_pin.formulations import PhaseFormulation

    tr, z = _limited(robot, speed=2.0)
    tol = 1e-3
    check = dense_check(tr, z, tol)
    np.testing.assert_array_equal(np.unique(check.linear.point), tr.dense_grid)
    np.testing.assert_array_equal(np.unique(check.rows.point), tr.dense_grid)
    lin = tr.linear_values(z, tr.dense_grid)
    rows = tr.path_rows(z, tr.dense_grid, jac=False)
    assert lin.values.max() > 0.1 * tol
    want = np.unique(np.concatenate((rows.point[rows.values > 0.1 * tol],
                                     lin.point[lin.values > 0.1 * tol])))  # fmt: skip
    np.testing.assert_array_equal(check.bad_points, want)
    p = rp.stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4, degree=6, periodic=True)
    ph = PhaseFormulation(robot, p.with_(zero_dynamics="exact"))
    s = np.arange(1, ph.degree) / ph.degree
    inner = ph.qa_start[:, None] + (ph.qa_end - ph.qa_start)[:, None] * s
    x = np.concatenate((inner.ravel(), [3.0]))
    check = dense_check(ph, x, tol)
    assert len(check.linear.values) == 0
    assert check.worst == ph.path_rows(x, ph.dense_grid, jac=False).values.max()


@pytest.mark.parametrize("stance", ["left", "right"])
def test_joint_range_rows_keep_the_zero_posture_offsets(bolt, stance):
    """Bolt's zero posture is not RABBIT's straight one (its joint angles are A q + angles0
    with angles0 != 0): the joint-range rows of a motion q = q0 + jq x are those of
    Pinocchio's joint angles in the configuration, offset included, for either stance."""
    from rabbit_pin.limits import affine_rows

    p = rp.ClimbProblem(stance=stance, limits=rp.Limits(knee=(0.1, 1.9)))
    assert np.abs(bolt.stance_map(stance).angles0).max() > 0.1
    rng = np.random.default_rng(3)
    n = 6
    q0, jq, x = 0.4 * rng.normal(size=(n, 5)), 0.1 * rng.normal(size=(n, 5, 3)), rng.normal(size=3)
    ranges = joint_ranges(bolt, p)
    zeros = np.zeros_like(q0)
    G, h, info = affine_rows(p, ranges, np.arange(n) * 0.1, q0, zeros, jq, np.zeros_like(jq))
    blocks = (G @ x - h).reshape(-1, n)[info.kind.reshape(-1, n)[:, 0] == "joint_range"]
    want, _ = _joint_range_rows(bolt, ranges, q0 + jq @ x, stance, (0.1, 1.9))
    np.testing.assert_allclose(blocks, want, atol=1e-12)


def test_no_rows_are_empty_rows_that_leave_a_concatenation_unchanged(robot):
    """path_rows with no kind asked, or only clearance with a zero margin (no clearance rows
    then: they are normalized by the margin), gives rows of length 0 with a Jacobian of nx
    columns; they, and empty_rows(nx), concatenate with any rows without changing a field or
    its type (kind str, slot int)."""
    from rabbit_pin.limits import Rows, empty_rows, path_rows

    tr, z = _limited(robot)
    p = tr.problem.with_(limits=dataclasses.replace(tr.problem.limits, clearance=0.0))
    rows = tr.path_rows(z)
    s, dyn = tr.dynamics(z)
    no_clearance = path_rows(robot, p, s, dyn, ("clearance",), True)
    for empty in (path_rows(robot, p, s, dyn, (), True), no_clearance, empty_rows(tr.size)):
        assert len(empty.values) == 0 and empty.jacobian.shape == (0, tr.size)
        for parts in ([empty, rows], [rows, empty]):
            both = Rows.concatenate(parts)
            for name in ("values", "jacobian", "kind", "point", "scale", "slot"):
                np.testing.assert_array_equal(getattr(both, name), getattr(rows, name))
                assert getattr(both, name).dtype == getattr(rows, name).dtype, name
    assert empty_rows(0).kind.dtype.kind == "U" and empty_rows(0).slot.dtype.kind == "i"


def test_dense_check_exchanges_points_where_only_a_linear_row_exceeds(robot):
    """Limits the motion keeps by far, but a speed limit below its fastest joint: the points
    the dense check exchanges are those where a speed row exceeds 0.1 tol, although no
    nonlinear row comes near its limit."""
    wide = dict(torque=1e4, mu=50.0, normal_force=1e-3, tau_v=1e4, clearance=0.0)
    tr, z = _limited(robot, speed=1.0)
    lin = tr.linear_values(z, tr.dense_grid)
    fastest = lin.values[lin.kind == "speed"].max() + 1.0  # max |dq_k| on the dense grid
    tr = TimePolynomial(tr.robot, tr.problem.with_(limits=rp.Limits(speed=0.95 * fastest, **wide)))
    tol = 1e-2
    rows = tr.path_rows(z, tr.dense_grid, jac=False)
    lin = tr.linear_values(z, tr.dense_grid)
    assert rows.values.max() < 0.0 < lin.values.max() < 0.1
    want = np.unique(lin.point[lin.values > 0.1 * tol])
    assert 0 < len(want) < len(tr.dense_grid)
    check = dense_check(tr, z, tol)
    np.testing.assert_array_equal(check.bad_points, want)
    assert check.worst == lin.values.max()


def test_near_rows_are_those_within_their_kinds_threshold_and_those_carried_before():
    """The rows an optimizer run carries: a row within ROW_THRESHOLDS[kind] of its limit (a
    kind not listed, tau_v, body or a push row, at any distance), nonlinear or linear; a
    clearance or joint-range row at lift-off or touch-down never (the boundary posture fixes
    it), other kinds there as anywhere. A row that joined a run joins every later one, found
    by its point and slot (not its index: the grid grows between runs), and the linear rows'
    slots are apart from the nonlinear ones'."""
    from types import SimpleNamespace

    from rabbit_pin.limits import BOUNDARY_KINDS, ROW_THRESHOLDS, Rows, near_rows

    end = 0.5
    form = SimpleNamespace(end=end)  # as a time polynomial of T = 0.5 s
    thr = {**ROW_THRESHOLDS, "tau_v": np.inf, "body": np.inf, "push friction": np.inf}
    kind, point, value, lin_value = [], [], [], []
    for k, limit in thr.items():
        t = limit if np.isfinite(limit) else 1e6
        # at an inner point: violated, just inside the threshold, 10 % beyond it (the linear
        # rows of the same slots the other way round)
        for v, lv in ((0.5, 0.5), (-0.9 * t, -1.1 * t), (-1.1 * t, -0.9 * t)):
            kind.append(k), point.append(0.2), value.append(v), lin_value.append(lv)
        for p in (0.0, end, 1e-9, end - 1e-9):  # at the limit, at the ends and just inside
            kind.append(k), point.append(p), value.append(0.0), lin_value.append(0.0)
    kind, point, value, lin_value = map(np.array, (kind, point, value, lin_value))
    n = len(kind)
    fixed = np.isin(kind, BOUNDARY_KINDS) & ((point == 0.0) | (point == end))
    limit = np.array([thr[k] for k in kind])

    def rows(idx, values):
        return Rows(values[idx], None, kind[idx], point[idx], np.ones(len(idx)),
                    np.arange(n)[idx])  # fmt: skip

    everything = np.arange(n)
    kept = set()
    mask, lmask = near_rows(form, rows(everything, value), lin_value,
                            rows(everything, lin_value), kept)  # fmt: skip
    np.testing.assert_array_equal(mask, (value > -limit) & ~fixed)
    np.testing.assert_array_equal(lmask, (lin_value > -limit) & ~fixed)
    assert mask.any() and lmask.any() and (mask != lmask).any()
    assert len(kept) == mask.sum() + lmask.sum()

    # the next run: every row far from its limit, the grid grown by a point (new slots there),
    # the rows in another order; only those that joined before (and the unlisted kinds) join
    new = dict(kind=kind, point=point)
    order = np.random.default_rng(5).permutation(2 * n)
    kind = np.concatenate((new["kind"], new["kind"]))[order]
    point = np.concatenate((new["point"], np.full(n, 0.3)))[order]
    far = -10.0 * np.where(np.isfinite(limit), limit, 1.0)
    far = np.concatenate((far, far))[order]
    before, lbefore = np.concatenate((mask, [False] * n)), np.concatenate((lmask, [False] * n))
    inf = np.concatenate((~np.isfinite(limit), ~np.isfinite(limit)))[order]
    fixed = np.concatenate((fixed, [False] * n))[order]
    slots = np.concatenate((everything, everything))[order]
    both = Rows(far, None, kind, point, np.ones(2 * n), slots)
    mask2, lmask2 = near_rows(form, both, far, both, kept)
    np.testing.assert_array_equal(mask2, (before[order] | inf) & ~fixed)
    np.testing.assert_array_equal(lmask2, (lbefore[order] | inf) & ~fixed)


def test_the_clearance_rows_are_the_swing_tibia_of_the_problems_stance(lopsided):
    """For a robot whose right tibia is 5 cm longer, each sample's worst clearance row is
    (need - d) / margin, d the least distance of the swing tibia of the problem's stance to
    the three treads (its five points) and to their nosings (the whole segment)."""

    from rabbit_pin.body import TIBIA_POINTS
    from rabbit_pin.limits import path_rows, required_clearance
    from rabbit_pin.motion import Dynamics
    from rabbit_pin.problem import TABLE2_START

    n = 30
    q = np.array(TABLE2_START) + np.random.default_rng(4).normal(0.0, 0.15, (n, 5))
    t = np.linspace(0.02, 0.58, n)
    s = rest_samples(q, t, 0.6)
    seen = []
    for stance in ("left", "right"):
        problem = rp.ClimbProblem(stance=stance, duration=0.6)
        st, m = problem.stairs, problem.limits.clearance
        dyn = Dynamics.along(lopsided, stance, s, False)
        rows = path_rows(lopsided, problem, s, dyn, ("clearance",), False)
        worst = np.array([rows.values[rows.point == ti].max() for ti in t])
        pts = lopsided.points(q, stance)
        a, b = pts["swing_foot"], pts["swing_knee"]
        f = np.array(TIBIA_POINTS)[None, :, None]
        pos = (a[:, None] + f * (b - a)[:, None]).reshape(-1, 2)
        d_box = outside_box_distance(pos, st.boxes())  # treads -1, 0, 1, the outer unbounded
        corners = st.nosings()[0]
        u = b - a
        w = np.clip(
            np.einsum("nki,ni->nk", corners[None] - a[:, None], u) / (u * u).sum(1)[:, None], 0, 1
        )
        d_nose = np.linalg.norm(a[:, None] + w[..., None] * u[:, None] - corners[None], axis=-1)
        d = np.minimum(d_box.reshape(n, -1).min(axis=1), d_nose.min(axis=1))
        outside = st.distance(pos).reshape(n, -1).min(axis=1) > 1e-6
        assert outside.sum() >= 10
        want = (required_clearance(problem, t, 0.6) - d) / m
        np.testing.assert_allclose(worst[outside], want[outside], rtol=0, atol=1e-9)
        seen.append(worst)
    assert np.abs(seen[0] - seen[1]).max() > 0.5  # the stances' tibias differ


def test_a_torque_limit_binding_both_ways_holds_in_the_solved_motion(robot):
    """At 45 N m the default climb's optimum presses two motors against the limit, one of
    them from below (joint 1 at -45 N m, where the unlimited optimum needs -28.8 N m on it
    and 57.8 N m on joint 2): the solve succeeds and no torque of the dense-grid motion lies
    beyond either bound (within 1e-6 of the limit)."""
    sol = rp.solve(rp.ClimbProblem(limits=rp.Limits(torque=45.0)), robot, starts=1)
    assert sol.success
    u = robot.inverse_dynamics(sol.q, sol.dq, sol.ddq, "left").u
    assert u.min() >= -45.0 - 1e-6 and u.max() <= 45.0 + 1e-6
    assert u.min() < -45.0 + 1e-3 and u.max() > 45.0 - 1e-3  # both bounds active


def test_path_rows_of_a_dynamics_given_without_its_stacked_jacobian(robot):
    """Dynamics.along keeps d (grf, tau) / dx side by side (d_dx), which the dynamic rows use;
    a Dynamics made with dtau_dx and dgrf_dx alone gives the same rows, and so do the values
    without Jacobian."""
    from rabbit_pin.limits import path_rows
    from rabbit_pin.motion import Dynamics

    tr, z = _limited(robot)
    s = tr.samples(z, jac=True)
    dyn = Dynamics.along(robot, tr.problem.stance, s, True)
    assert dyn.d_dx.shape == (len(s.t), 7, tr.size)
    np.testing.assert_array_equal(dyn.d_dx[:, :2], dyn.dgrf_dx)
    np.testing.assert_array_equal(dyn.d_dx[:, 2:], dyn.dtau_dx)
    given = Dynamics(dyn.idd, dyn.dtau_dx.copy(), dyn.dgrf_dx.copy())
    want = path_rows(robot, tr.problem, s, dyn, tr.path_kinds, True)
    got = path_rows(robot, tr.problem, s, given, tr.path_kinds, True)
    np.testing.assert_array_equal(got.values, want.values)
    np.testing.assert_array_equal(got.jacobian, want.jacobian)
    values = path_rows(robot, tr.problem, s, Dynamics(dyn.idd), tr.path_kinds, False)
    assert values.jacobian is None
    np.testing.assert_array_equal(values.values, want.values)
    np.testing.assert_array_equal(values.kind, want.kind)
