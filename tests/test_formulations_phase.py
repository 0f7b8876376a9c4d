"""Exact zero dynamics (``rabbit_pin.formulations.phase``, virtual constraints in a phase):
quadratures and consistency."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import right_stance_step

import rabbit_pin as rp
from rabbit_pin.formulations import PhaseFormulation
from rabbit_pin.model.dynamics import mass_matrix


@pytest.fixture(scope="module")
def tr(robot):
    p = rp.stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4, degree=6, periodic=True)
    tr = PhaseFormulation(robot, p.with_(zero_dynamics="exact"))
    return tr


def _x(tr, rate=3.0):
    s = np.arange(1, tr.degree) / tr.degree
    inner = tr.qa_start[:, None] + (tr.qa_end - tr.qa_start)[:, None] * s
    inner[3] += 0.6 * np.sin(np.pi * s)  # swing knee bent
    return np.concatenate((inner.ravel(), [rate]))


def test_virtual_constraints_meet_the_boundary_configurations(tr):
    x = _x(tr)
    (q, _, _), _ = tr.geometry(x, np.array([0.0, 1.0]))
    assert np.allclose(q[0], tr.problem.q_start, atol=1e-12)
    assert np.allclose(q[1], tr.problem.q_end, atol=1e-12)
    assert np.allclose(q @ tr.c, [tr.theta_plus, tr.theta_minus], atol=1e-12)


def _zeta_by_trapezoid(tr, robot, x, s):
    """zeta = sigma^2/2 at the phases s (fine, from 0) by the trapezoid rule on -g1 I, from
    zeta0 = (I(0) theta_dot+)^2 / 2, with g1 and I from the dynamics (not the formulation's
    Chebyshev interpolants); and I at s."""
    (q, qp, _), _ = tr.geometry(x, s)
    zero = np.zeros_like(q)
    g1 = robot.inverse_dynamics(q, zero, zero, "left").tau_v
    inertia = np.einsum("ni,ni->n", mass_matrix(robot, q, "left")[:, 0, :], qp)
    integrand = -g1 * inertia * tr.span
    zeta0 = 0.5 * (inertia[0] * x[-1]) ** 2
    steps = 0.5 * (integrand[1:] + integrand[:-1]) * np.diff(s)
    return zeta0 + np.concatenate(([0.0], np.cumsum(steps))), inertia


def test_zero_dynamics_quadratures_against_a_fine_grid(tr, robot):
    """zeta = sigma^2/2 and t(theta) from the Chebyshev interpolants against a 20 001-point
    trapezoid of -g1 I and 1/theta_dot."""
    x = _x(tr)
    s = np.linspace(0.0, 1.0, 20001)
    zeta_ref, inertia = _zeta_by_trapezoid(tr, robot, x, s)
    m = tr.samples(x, s)
    t, dq = m.t, m.dq
    zeta = 0.5 * (inertia * (dq @ tr.c)) ** 2
    assert zeta.min() > 0.0
    assert np.allclose(zeta, zeta_ref, rtol=1e-7, atol=1e-7 * zeta_ref.max())
    rate = dq @ tr.c
    inv = tr.span / rate
    t_ref = np.concatenate(([0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(s))))
    assert np.allclose(t, t_ref, atol=1e-8)


def test_velocity_and_acceleration_are_consistent_along_the_step(tr):
    """theta_ddot from the unactuated row equals d(theta_dot)/dt of the integrated velocity
    (central differences in time): the step obeys the zero dynamics between samples too."""
    x = _x(tr)
    s = np.linspace(0.0, 1.0, 4001)
    m = tr.samples(x, s)
    t, q, dq, ddq = m.t, m.q, m.dq, m.ddq
    rate, acc = dq @ tr.c, ddq @ tr.c
    num = np.gradient(rate, t)
    assert np.allclose(num[5:-5], acc[5:-5], rtol=1e-4, atol=1e-4 * np.abs(acc).max())
    qd_num = np.gradient(q, t, axis=0)
    assert np.allclose(qd_num[5:-5], dq[5:-5], atol=1e-4 * np.abs(dq).max())


def _fd(f, x, h=1e-6):
    return np.stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))], -1)


def test_path_rows_jacobian_against_finite_differences(tr):
    """The phase formulation's analytic Jacobian of every path row (torque, friction, normal,
    the clearance rows of the tibia points and of the tibia segment against each nosing,
    speed, joint range, momentum) against central differences, on a coarse grid."""
    x = _x(tr)
    pts = np.linspace(0.0, 1.0, 11)
    rows = tr.path_rows(x, pts)
    assert {"torque", "friction", "normal", "clearance", "speed", "momentum"} <= set(rows.kind)
    num = _fd(lambda y: tr.path_rows(y, pts, jac=False).values, x)
    scale = np.maximum(1.0, np.abs(num).max(axis=1, keepdims=True))
    err = np.abs(num - rows.jacobian) / scale
    assert err.max() < 1e-5, rows.kind[np.argmax(err.max(axis=1))]
    # 5 tibia points x 3 tread boxes + the segment against 2 nosings at each point, and they
    # depend on x at the 9 interior points
    clear = rows.kind == "clearance"
    assert clear.sum() == 11 * (5 * 3 + 2)
    live = clear & (np.abs(rows.jacobian).max(axis=1) > 0)
    assert live.sum() == 9 * (5 * 3 + 2)
    ends = clear & ((rows.point == 0.0) | (rows.point == 1.0))  # fixed by the end postures
    assert ends.sum() == 2 * (5 * 3 + 2) and np.all(rows.values[ends] == -1.0)


def test_cost_against_a_fine_trapezoid_in_time(tr, ref):
    """J = int sum u^2 dt by the formulation's quadrature in theta against a 4001-point
    trapezoid in time of the independent model's torques along the same motion."""
    x = _x(tr)
    m = tr.samples(x, np.linspace(0.0, 1.0, 4001))
    u = ref.inverse_dynamics_batch(m.q, m.dq, m.ddq)[0][:, 1:]
    fine = np.trapezoid(np.sum(u**2, axis=1), m.t)
    assert tr.cost(x) == pytest.approx(fine, rel=1e-5)
    J, g = tr.cost(x, gradient=True)
    num = _fd(tr.cost, x)
    assert np.abs(num - g).max() < 1e-5 * np.abs(g).max()


def test_speed_and_joint_rows_of_the_phase_motion_are_nonlinear_rows(tr):
    """The phase motion is not affine in x: no linear rows; its speed rows are among the path
    rows, (+-dq_k - v)/v of the motion at each point, with slots of their own (no row shares a
    point and a slot with another), and no Jacobian when none is asked for."""
    x = _x(tr)
    G, h, info = tr.linear_path_rows()
    assert G.shape == (0, tr.size) and h.shape == (0,) and len(info.values) == 0
    assert len(tr.linear_values(x).values) == 0
    pts = np.linspace(0.0, 1.0, 7)
    rows = tr.path_rows(x, pts)
    assert tr.path_rows(x, pts, jac=False).jacobian is None
    s = tr.samples(x, pts)
    np.testing.assert_array_equal(tr.motion(x, pts).q, s.q)  # what a Solution reports
    v = tr.problem.limits.speed
    n = len(pts)
    speed = rows.values[rows.kind == "speed"].reshape(10, n)  # one block of points per row
    want = [(sg * s.dq[:, k] - v) / v for k in range(5) for sg in (1.0, -1.0)]
    np.testing.assert_allclose(speed, want, atol=1e-12)
    want = []
    for row, off, lo, hi, _ in tr.ranges:
        angle = s.q @ row + off
        want += [(angle - hi) / (hi - lo), (lo - angle) / (hi - lo)]
    np.testing.assert_allclose(rows.values[rows.kind == "joint_range"].reshape(-1, n), want,
                               atol=1e-12)  # fmt: skip
    keys = set(zip(rows.point.tolist(), rows.slot.tolist(), strict=True))
    assert len(keys) == len(rows.values)


def test_end_rows_are_the_duration_and_the_strike_of_the_motions_own_end(tr, robot):
    """equalities: T - duration (T a 20 001-point trapezoid of dt = dtheta / theta_dot) and
    dq(0) - impact(q(T), dq(T)).dq; inequalities: the strike's impulse (F_z >= MIN_IMPULSE,
    |F_x| <= mu F_z, per kg) and the old stance foot's lift-off speed, from the impact of the
    motion's end. Asked again at another x, or at an x changed in place, they follow it; their
    Jacobians against central differences."""
    from rabbit_pin.transition import MIN_IMPULSE, MIN_LIFTOFF_SPEED

    p, mass = tr.problem, robot.total_mass
    s = np.linspace(0.0, 1.0, 20001)
    x2 = _x(tr, rate=2.5)
    x2[:-1] += 0.02 * np.sin(np.arange(tr.size - 1))
    x = _x(tr)
    for y in (x, x2, x):
        m = tr.samples(y, s)
        inv = tr.span / (m.dq @ tr.c)
        T = np.sum(0.5 * (inv[1:] + inv[:-1]) * np.diff(s))
        imp = robot.impact(m.q[-1], m.dq[-1], p.stance)
        (fx, fz), up = imp.impulse / mass, imp.liftoff_velocity[1]
        eq, ineq = tr.equalities(y)[0], tr.inequalities(y)[0]
        assert eq[0] == pytest.approx(T - p.duration, abs=1e-8)
        assert tr.samples(y, s[:16001:4000]).duration == pytest.approx(T, abs=1e-8)
        np.testing.assert_allclose(eq[1:], m.dq[0] - imp.dq, atol=1e-8)
        want = [MIN_IMPULSE / mass - fz, fx - p.limits.mu * fz, -fx - p.limits.mu * fz,
                MIN_LIFTOFF_SPEED - up]  # fmt: skip
        np.testing.assert_allclose(ineq, want, atol=1e-8)
        y[-1] += 0.1  # changed in place: a new point
        assert tr.equalities(y)[0][0] != eq[0]
        y[-1] -= 0.1
    _, J = tr.equalities(x)
    num = _fd(lambda y: tr.equalities(y, jac=False)[0], x)
    np.testing.assert_allclose(J, num, rtol=0, atol=1e-6 * np.abs(num).max())
    single = PhaseFormulation(robot, p.with_(periodic=False))  # no impact: the duration alone
    assert single.equalities(x)[0].shape == (1,) and single.inequalities(x) is None
    inner = np.linspace(0.0, 0.8, 5)  # the duration's derivative from samples short of the end
    num = _fd(lambda y: np.array([tr.samples(y, inner).duration]), x)
    np.testing.assert_allclose(tr.samples(x, inner, jac=True).dT_dx, num[0], atol=1e-6)
    _, J = tr.inequalities(x)
    num = _fd(lambda y: tr.inequalities(y, jac=False)[0], x)
    np.testing.assert_allclose(J, num, rtol=0, atol=1e-6 * np.abs(num).max())


def test_end_rows_not_asked_for_their_jacobian_have_none_and_the_same_values(tr, robot):
    """equalities and inequalities with jac=False (what the optimizers call for the values
    alone): the values of jac=True and no Jacobian, periodic or not (a single step has the
    duration row alone and no inequalities)."""
    x = _x(tr)
    single = PhaseFormulation(robot, tr.problem.with_(periodic=False))
    for rows in (tr.equalities, tr.inequalities, single.equalities):
        want = rows(x)
        values, J = rows(x, jac=False)
        assert J is None and want[1].shape == (len(values), tr.size)
        np.testing.assert_array_equal(values, want[0])
    assert single.inequalities(x, jac=False) is None


def test_push_rows_are_the_limits_along_both_pushed_motions(tr, robot):
    """With a push p on dq1 at lift-off, the rows "push torque / friction / normal /
    momentum" are the rows of the same step without a push along the motions that start at
    theta_dot+ +- M[0, 0] p / I(theta+) (sigma changes by M[0, 0] p, I = M[0, :] dq/dtheta at
    lift-off), one block of slots per sign; the nominal rows are unchanged; the push rows'
    Jacobian against central differences."""
    p = tr.problem.with_(push=0.3)
    pushed = PhaseFormulation(robot, p)
    x, pts = _x(tr), np.linspace(0.0, 1.0, 6)
    rows = pushed.path_rows(x, pts)
    nominal = tr.path_rows(x, pts)
    own = ~np.char.startswith(rows.kind.astype(str), "push")
    for name in ("values", "kind", "point", "slot"):
        np.testing.assert_array_equal(getattr(rows, name)[own], getattr(nominal, name))
    M = mass_matrix(robot, np.array(p.q_start)[None], p.stance)[0]
    (_, qp, _), _ = tr.geometry(x, np.array([0.0]))
    for k, sign in enumerate((1.0, -1.0)):
        xp = x.copy()
        xp[-1] += sign * M[0, 0] * 0.3 / (M[0] @ qp[0])
        ref = tr.path_rows(xp, pts, jac=False)
        block = (rows.slot >= 30_000 + 100 * k) & (rows.slot < 30_100 + 100 * k)
        for kind in ("torque", "friction", "normal", "momentum"):
            if kind == "momentum":
                sel = (rows.kind == "push momentum") & (rows.slot == 20_001 + k)
            else:
                sel = block & (rows.kind == f"push {kind}")
            want = ref.values[ref.kind == kind]
            assert sel.sum() == len(want) > 0, (kind, k)
            np.testing.assert_allclose(rows.values[sel], want, rtol=0, atol=1e-9)
    keys = set(zip(rows.point.tolist(), rows.slot.tolist(), strict=True))
    assert len(keys) == len(rows.values) and rows.slot.dtype.kind == "i"  # rows' identities
    push = ~own
    num = _fd(lambda y: pushed.path_rows(y, pts, jac=False).values[push], x)
    scale = np.maximum(1.0, np.abs(num).max(axis=1, keepdims=True))
    assert (np.abs(num - rows.jacobian[push]) / scale).max() < 1e-5


def test_the_phase_is_the_angle_from_the_stance_foot_to_the_hip(tr, robot):
    """theta = c.q is the angle of the line from the stance foot to the hip, from the
    vertical (RABBIT's tibia and femur are equally long: exact), at any posture."""
    q = np.array(tr.problem.q_start) + 0.3 * np.random.default_rng(4).normal(size=(6, 5))
    st = tr.problem.stance
    d = robot.point_kinematics("hip", q, None, st).position
    d = d - robot.point_kinematics("stance_foot", q, None, st).position
    np.testing.assert_allclose(q @ tr.c, np.arctan2(d[:, 0], d[:, 1]), rtol=0, atol=1e-12)


def test_the_grid_is_the_sorted_distinct_phases_the_rows_are_taken_at(tr, robot):
    """The default grid is problem.samples equally spaced phases; set_grid sorts the points,
    merges those equal to 12 decimals and puts those as close to 0 and 1 at the step's ends
    exactly; the path rows are taken at the grid."""
    form = PhaseFormulation(robot, tr.problem)
    x = _x(tr)
    np.testing.assert_allclose(form.grid, np.linspace(0.0, 1.0, tr.problem.samples), atol=1e-12)
    np.testing.assert_array_equal(np.unique(form.path_rows(x, jac=False).point), form.grid)
    form.set_grid([0.7, 0.2, 0.2 + 3e-13, 1.0, 0.0])
    np.testing.assert_array_equal(form.grid, [0.0, 0.2, 0.7, 1.0])
    form.set_grid([3e-13, 0.5, 1.0 - 3e-13])  # the step's ends, as rounding leaves them
    np.testing.assert_array_equal(form.grid, [0.0, 0.5, 1.0])
    form.set_grid([0.7, 0.2, 0.2 + 3e-13, 1.0, 0.0])
    rows = form.path_rows(x, jac=False)
    np.testing.assert_array_equal(
        rows.values, form.path_rows(x, [0.0, 0.2, 0.7, 1.0], False).values
    )


def test_momentum_rows_against_a_fine_grid_at_a_slow_start(tr, robot):
    """A slow start (sigma^2/2 at lift-off below 1): the momentum rows are
    (MIN_ZETA_FRACTION zeta0 - zeta) / zeta0 with zeta from a 20 001-point trapezoid of
    -g1 I, and their Jacobian agrees with central differences; where the step stalls, the
    velocity is the floored one."""
    from rabbit_pin.formulations.phase import MIN_ZETA_FRACTION, ZETA_FLOOR

    x = _x(tr, rate=0.08)
    s = np.linspace(0.0, 1.0, 20001)
    zeta, inertia = _zeta_by_trapezoid(tr, robot, x, s)
    zeta0 = zeta[0]
    assert zeta0 < 1.0
    pts = np.linspace(0.0, 1.0, 6)
    rows = tr.path_rows(x, pts)
    mom = rows.kind == "momentum"
    want = (MIN_ZETA_FRACTION * zeta0 - zeta[::4000]) / zeta0
    np.testing.assert_allclose(rows.values[mom], want, rtol=0, atol=1e-6)
    num = _fd(lambda y: tr.path_rows(y, pts, jac=False).values[mom], x)
    np.testing.assert_allclose(rows.jacobian[mom], num, rtol=0, atol=1e-5 * np.abs(num).max())
    # the step stalls (zeta < 0) midway: there zeta is floored at ZETA_FLOOR zeta0 before its
    # square root, theta_dot = sqrt(2 ZETA_FLOOR zeta0) / I, and so are its derivatives
    stalled = zeta[::4000] < -1.0
    assert stalled.any() and (zeta[::4000] > 1e-3).any()
    m = tr.samples(x, pts, jac=True)
    floor = np.sqrt(2.0 * ZETA_FLOOR * zeta0) / inertia[::4000]
    np.testing.assert_allclose((m.dq @ tr.c)[stalled], floor[stalled], rtol=1e-9, atol=0)
    num = _fd(lambda y: tr.samples(y, pts).dq[stalled].ravel(), x)
    jdq = m.jdq[stalled].reshape(len(num), -1)
    np.testing.assert_allclose(jdq, num, rtol=0, atol=1e-6 * np.abs(num).max())


def test_the_motion_starts_at_the_decisions_theta_dot(tr):
    """theta_dot at lift-off is x's last entry, whether the step starts fast, slowly
    (sigma0 < 1) or backwards; a forward step's time runs forward; a standing start keeps
    every sample and derivative finite."""
    s = np.array([0.0, 0.5])
    for rate in (3.0, 0.05, -3.0):
        m = tr.samples(_x(tr, rate), s)
        assert (m.dq @ tr.c)[0] == pytest.approx(rate, rel=1e-12)
        assert np.sign(m.t[1]) == np.sign(rate)
    # a standing start stalls at once: zeta is floored, every quantity stays finite
    m = tr.samples(_x(tr, 0.0), np.linspace(0.0, 1.0, 5), jac=True)
    for a in (m.t, m.dq, m.ddq, m.jdq, m.jddq, m.dt_dx, m.dT_dx):
        assert np.all(np.isfinite(a))


def _bernstein(degree: int, s: np.ndarray) -> np.ndarray:
    """(N, degree+1) Bernstein polynomials at s, from their definition."""
    from math import comb

    k = np.arange(degree + 1)
    binomial = np.array([comb(degree, j) for j in k])
    return binomial * s[:, None] ** k * (1 - s[:, None]) ** (degree - k)


def test_fit_is_the_least_squares_bezier_of_a_sampled_motion(tr):
    """fit (how a time-polynomial solution seeds the phase formulation) reads each sample's
    phase s = (c.q - theta+) / span, keeps the samples with 0 <= s <= 1 (to 1e-9), and
    returns the Bezier coefficients of q2..q5 in s, ends fixed at the boundary postures,
    that fit them best in least squares (here against the definition of the Bernstein
    polynomials), and theta_dot(0) from the first sample's rates. A motion the basis
    represents fits back to its own x. Samples beyond the step's phases do not count, even
    where the phase turns back; within them (the ends included) a phase that does not
    increase is refused."""
    x0 = _x(tr)
    s = np.linspace(-0.1, 1.1, 25)  # s = 0 and 1 are samples, two on each side are not
    (q, _, _), _ = tr.geometry(x0, s)
    rng = np.random.default_rng(8)
    dq = rng.normal(size=(len(s), 5))
    t = np.linspace(0.0, 0.5, len(s))  # not read: the phase orders the samples
    np.testing.assert_allclose(tr.fit(t, q, dq), np.r_[x0[:-1], dq[0] @ tr.c], atol=1e-10)
    q = q.copy()
    q[:, 1:] += 0.02 * np.sin(np.arange(4) + 7.0 * s[:, None])  # not a Bezier of its degree
    q[:, 0] = tr.theta_plus + tr.span * s + tr.w * q[:, 1]  # the same phases
    keep = (s > -1e-6) & (s < 1 + 1e-6)
    assert keep.sum() == len(s) - 4
    B = _bernstein(tr.degree, np.clip(s[keep], 0.0, 1.0))
    rhs = q[keep, 1:] - np.outer(B[:, 0], tr.qa_start) - np.outer(B[:, -1], tr.qa_end)
    inner = np.linalg.lstsq(B[:, 1:-1], rhs, rcond=None)[0]
    want = np.r_[inner.T.ravel(), dq[0] @ tr.c]
    np.testing.assert_allclose(tr.fit(t, q, dq), want, rtol=0, atol=1e-10)
    assert np.abs(want[:-1] - x0[:-1]).max() > 1e-3  # the fit did move
    n = len(s)  # outside the step's phases the motion may turn back: those samples are ignored
    for order in ([1, 0, *range(2, n)], [*range(n - 2), n - 1, n - 2]):
        np.testing.assert_allclose(tr.fit(t, q[order], dq), want, rtol=0, atol=1e-10)
    refused = "^the initial motion's phase theta does not increase$"
    # backwards, or a phase repeated within the step, at its lift-off (s = 0) or touch-down
    assert abs(s[2]) < 1e-12 and abs(s[22] - 1.0) < 1e-12
    for bad in (q[::-1], q[[*range(6), *range(5, n)]], q[[*range(3), *range(2, n)]],
                q[[*range(23), *range(22, n)]]):  # fmt: skip
        with pytest.raises(rp.errors.InvalidArgumentError, match=refused):
            tr.fit(t[: len(bad)], bad, dq[: len(bad)])


def test_the_straight_line_seed_moves_each_joint_at_a_constant_rate_in_the_phase(tr):
    """straight_line(theta_dot) is the x whose actuated coordinates go from the lift-off
    posture to the touch-down posture in a straight line in s (a Bezier with equally spaced
    coefficients), starting at theta_dot (1 rad/s unless told); fit gives it back from its
    own samples. decision() takes any sequence of numbers as a float vector."""
    s = np.linspace(0.0, 1.0, 11)
    for x, rate in ((tr.straight_line(), 1.0), (tr.straight_line(2.5), 2.5)):
        assert x.shape == (tr.size,) and x[-1] == rate
        (q, _, _), _ = tr.geometry(x, s)
        line = tr.qa_start + s[:, None] * (tr.qa_end - tr.qa_start)
        np.testing.assert_allclose(q[:, 1:], line, rtol=0, atol=1e-12)
        dq = np.zeros((len(s), 5))
        dq[0] = [rate, 0.0, 0.0, 0.0, 0.0]  # theta_dot = c.dq = dq1
        np.testing.assert_allclose(tr.fit(s, q, dq), x, rtol=0, atol=1e-12)
    d = tr.decision([1, 2, 3])
    assert d.dtype == float and d.tolist() == [1.0, 2.0, 3.0]


def test_a_phase_steps_report_and_seed(tr, robot):
    """What a solve reads from the formulation besides its rows: the phase (c, theta+-,
    theta_dot+ = x's last entry; solution.json's solver.phase), the duration error (the
    duration row), the time-polynomial problem that seeds it (the same step with bounded
    zero dynamics and no push rows) and which kinds of end rows it has (the duration always,
    the strike's inequalities only for a periodic step)."""
    x = _x(tr, rate=2.7)
    info = tr.info(x)
    assert set(info) == {"formulation", "phase", "quadrature"}
    # written as solution.json's solver.formulation
    assert info["formulation"] == "virtual constraints in theta = c.q, exact zero dynamics"
    assert info["phase"] == {"c": tr.c.tolist(), "theta_plus": tr.theta_plus,
                             "theta_minus": tr.theta_minus, "theta_dot_plus": 2.7}  # fmt: skip
    assert tr.theta_minus == pytest.approx(tr.c @ tr.problem.q_end, abs=0)
    assert tr.theta_plus == pytest.approx(tr.c @ tr.problem.q_start, abs=0)
    extra = tr.extra_metrics(x)
    assert extra == {"duration_error": tr.equalities(x, jac=False)[0][0]}
    assert extra["duration_error"] == pytest.approx(
        tr.samples(x, np.array([0.0, 1.0])).duration - tr.problem.duration, abs=1e-14
    )
    pushed = tr.problem.with_(push=0.3)
    seed = PhaseFormulation(robot, pushed).seed_problem()
    assert seed.zero_dynamics == "bound" and seed.push == 0.0
    assert seed.with_(zero_dynamics="exact", push=0.3) == pushed
    assert tr.has_equalities() is True and tr.has_inequalities() is True
    single = PhaseFormulation(robot, tr.problem.with_(periodic=False))
    assert single.has_equalities() is True and single.has_inequalities() is False


def test_a_right_stance_of_legs_that_differ_is_that_stances_dynamics(lopsided):
    """For a robot whose right tibia is 5 cm longer, standing on it: the exact zero dynamics
    leave no unactuated torque in that stance (1e-12 N m; the other stance's dynamics would
    need 27 N m), and both formulations' cost is the integral of that stance's torques
    squared (a 4001-point trapezoid in time: within 4e-7 of it; the other stance's is 5e-4
    and 8e-4 off)."""
    from rabbit_pin.formulations.time_polynomial import TimePolynomial

    p = right_stance_step(lopsided)
    ph = PhaseFormulation(lopsided, p.with_(zero_dynamics="exact"))
    tp = TimePolynomial(lopsided, p)
    x, z = _x(ph), tp.param.straight_line()
    s = ph.samples(x, np.linspace(0.0, 1.0, 2001))
    idd = {st: lopsided.inverse_dynamics(s.q, s.dq, s.ddq, st) for st in ("right", "left")}
    assert np.abs(idd["right"].tau_v).max() < 1e-9 < 1.0 < np.abs(idd["left"].tau_v).max()
    for form, dec, grid in ((ph, x, np.linspace(0.0, 1.0, 4001)),
                            (tp, z, np.linspace(0.0, p.duration, 4001))):  # fmt: skip
        fine = form.samples(dec, grid)
        J = {st: np.trapezoid((lopsided.inverse_dynamics(fine.q, fine.dq, fine.ddq, st).u ** 2)
                              .sum(axis=1), fine.t) for st in ("right", "left")}  # fmt: skip
        assert form.cost(dec) == pytest.approx(J["right"], rel=1e-5)
        assert form.cost(dec, gradient=True)[0] == pytest.approx(J["right"], rel=1e-5)
        assert abs(J["left"] / J["right"] - 1.0) > 1e-4


def test_a_step_whose_hip_goes_back_is_refused_naming_the_phase(robot):
    """The exact zero dynamics need the phase (the stance foot-to-hip angle) to increase: a
    step whose swing foot still lands on the next tread but whose hip ends 5 cm behind where
    it started (an end posture placed by least squares) is refused, with the phase's range."""
    from scipy.optimize import least_squares

    start = rp.ClimbProblem()
    p0 = robot.points(np.array(start.q_start))

    def miss(q):
        p = robot.points(q)
        lean = (p["head"] - p["hip"])[0] - (p0["head"] - p0["hip"])[0]
        return np.r_[p["swing_foot"] - [0.4, 0.2], p["hip"][0] - p0["hip"][0] + 0.05, lean]

    q_end = least_squares(miss, start.q_end, xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    assert np.abs(miss(q_end)).max() < 1e-12
    p = start.with_(q_end=tuple(q_end), zero_dynamics="exact")
    want = (r"^exact zero dynamics: the phase theta = q1 - 0\.500 q2 \(foot-to-hip angle\) goes "
            r"from -0\.3952 to -0\.4569 rad; expected it to increase over the step$")  # fmt: skip
    with pytest.raises(rp.errors.InvalidArgumentError, match=want):
        PhaseFormulation(robot, p)


def test_a_push_adds_to_sigma_the_momentum_it_gives_about_the_stance_foot(lopsided):
    """push_sigma: a push of dq1 at lift-off adds to sigma the angular momentum it gives the
    robot about its stance foot (Pinocchio's centroidal momentum, moved to the foot), for the
    right stance of a robot whose right tibia is 5 cm longer (the left stance's is 8 % less)."""
    import pinocchio as pin

    p = right_stance_step(lopsided).with_(zero_dynamics="exact", push=0.4)
    q0 = np.array(p.q_start)

    def momentum(dq):
        x, v = lopsided.configuration(q0, "right"), lopsided.velocity(q0, dq, "right")
        data = lopsided.model.createData()
        h = pin.computeCentroidalMomentum(lopsided.model, data, x, v)
        return h.angular[1] + np.cross(data.com[0], h.linear)[1]  # about the foot, the origin

    push = momentum(np.array([0.4, 0.0, 0.0, 0.0, 0.0])) - momentum(np.zeros(5))
    assert PhaseFormulation(lopsided, p).push_sigma == pytest.approx(push, rel=1e-12)
    assert mass_matrix(lopsided, q0[None], "left")[0, 0, 0] * 0.4 < 0.95 * push
