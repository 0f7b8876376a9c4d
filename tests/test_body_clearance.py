"""Issue #14: every body segment against the whole flight of stairs.

The exact segment distance (:meth:`Stairs.segment_clearance`) against dense sampling, the flight
(no tread left out, none unbounded), the body rows' Jacobian against central differences, the
``min_body_clearance`` metric and the refusal of stairs the robot cannot stand on.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from helpers import outside_box_distance, rest_samples

from rabbit_pin.body import (
    BODY_ROW_POINTS,
    BODY_SEGMENTS,
    TIBIA_POINTS,
    body_clearance,
    body_flight,
    body_rows,
    flight_beyond,
    least_body_clearance,
)
from rabbit_pin.errors import InvalidArgumentError
from rabbit_pin.formulations import formulation_for
from rabbit_pin.limits import path_rows
from rabbit_pin.model import load_rabbit
from rabbit_pin.motion import Dynamics
from rabbit_pin.postures import stair_problem
from rabbit_pin.problem import TABLE2_START, ClimbProblem
from rabbit_pin.solution import metrics
from rabbit_pin.stairs import Stairs

STAIRS = [
    Stairs(0.4, 0.2),
    Stairs(0.25, 0.18),
    Stairs(0.4, -0.2),
    Stairs(0.4, 0.0),
    Stairs(0.05, 0.2),
]


@pytest.fixture(scope="module")
def robot():
    return load_rabbit()


def _dense_min(st: Stairs, a: np.ndarray, b: np.ndarray, n: int = 20_001) -> np.ndarray:
    """The minimum of the point distance over n samples of each segment, refined by 2001
    samples within two spacings of the best one (a resolution of about 1e-8 m)."""
    s = np.linspace(0.0, 1.0, n)
    pts = a[:, None, :] + s[None, :, None] * (b - a)[:, None, :]
    d = st.distance(pts)
    best = s[d.argmin(axis=1)]
    fine = np.clip(best[:, None] + np.linspace(-2.0, 2.0, 2001)[None, :] / (n - 1), 0.0, 1.0)
    pts = a[:, None, :] + fine[..., None] * (b - a)[:, None, :]
    return np.minimum(d.min(axis=1), st.distance(pts).min(axis=1))


def test_the_deepest_point_of_a_segment_inside_a_box_is_found():
    """The known defect: the depth of a segment cutting into the stairs was under-reported
    (-0.0506 m where dense sampling gave -0.0513 m): the points where two face distances are
    equal were no candidates. This segment, into the stance tread, was reported at -0.111 m by
    the old candidates; it is 0.180 m deep."""
    st = Stairs(0.4, 0.2)
    a, b = np.array([[-0.15, 0.05]]), np.array([[0.19, -0.18]])
    exact = st.segment_clearance(a, b)[0]
    dense = _dense_min(st, a, b, 200_001)[0]
    assert exact == pytest.approx(-0.18, abs=1e-12)
    assert exact <= dense + 1e-12  # never shallower than any sampled point
    assert exact == pytest.approx(dense, abs=2e-6)


# the paper's stairs in the fast suite, the others slow (docs/testing.md)
@pytest.mark.parametrize(
    "st", [STAIRS[0], *(pytest.param(s, marks=pytest.mark.slow) for s in STAIRS[1:])], ids=str
)
def test_segment_clearance_is_the_minimum_of_the_point_distance(st):
    rng = np.random.default_rng(14)
    n = 12 if st.tread < 0.1 else 60
    a = rng.uniform(-0.7, 0.7, (n, 2))
    b = a + rng.uniform(-0.45, 0.45, (n, 2))
    exact = st.segment_clearance(a, b)
    dense = _dense_min(st, a, b)
    # no sampled point of a segment is nearer (or deeper) than the exact value: a missed
    # candidate of 1e-5 m would show here
    assert np.all(exact <= dense + 1e-12)
    # and the exact value is attained: within 1e-7 m of the refined dense minimum (a candidate
    # that over-reports by 1e-5 would show too)
    assert np.all(dense - exact <= 1e-7)
    assert (exact < 0).any() and (exact > 0).any()


@pytest.mark.parametrize("st", STAIRS, ids=str)
def test_the_least_segment_clearance_is_the_exact_minimum(st):
    """least_segment_clearance (exact only where its Lipschitz bounds allow the least) equals
    the least of segment_clearance exactly, on sets of segments outside, touching and inside
    the stairs, long and short; a bound too loose by a spacing would show as a miss."""
    rng = np.random.default_rng(15)
    for n in (1, 3, 40):
        for spread in (0.05, 0.45):
            a = rng.uniform(-0.7, 0.7, (n, 2))
            b = a + rng.uniform(-spread, spread, (n, 2))
            assert st.least_segment_clearance(a, b) == st.segment_clearance(a, b).min()
    if st == Stairs(0.4, 0.2):
        # a segment passing 5 cm from the nosing corner (0.2, 0.2) between its bound points
        # (7.1 cm), and a short one 6 cm above tread 0: the first holds the least
        c, off, along = np.array([0.2, 0.2]), np.array([-1.0, 1.0]) / 2**0.5, np.ones(2) / 2**0.5
        a = np.array([c + 0.05 * off - 0.15 * along, [-0.1, 0.06]])
        b = np.array([c + 0.05 * off + 0.65 * along, [-0.05, 0.06]])
        assert st.least_segment_clearance(a, b) == pytest.approx(0.05, abs=1e-12)
        # the same line 1.6 m long: its bound points 20 cm apart, the nearest at 10.6 cm
        a[0], b[0] = c + 0.05 * off - 0.1 * along, c + 0.05 * off + 1.5 * along
        assert st.least_segment_clearance(a, b) == pytest.approx(0.05, abs=1e-12)
    foot = np.array([[0.0, 0.0]] * 5)  # standing on the tread: 0 exactly
    assert st.least_segment_clearance(foot, foot + [0.0, 0.45]) == 0.0
    assert st.least_segment_clearance(np.zeros((0, 2)), np.zeros((0, 2))) == np.inf


def test_least_body_clearance_is_the_least_of_body_clearance(robot):
    """The metric's cheaper path against body_clearance over every sample: each segment's
    least, and the swing tibia everywhere (NaN at the ends), on a straight line in q that
    swings the foot through the nosing, and on 1 cm treads (the stance leg in a wall)."""
    problem = stair_problem(robot, rise=0.2, tread=0.4)
    t = np.linspace(0.0, problem.duration, 81)
    s = t / problem.duration
    q = np.array(problem.q_start) + s[:, None] * (np.array(problem.q_end) - problem.q_start)
    for stairs in (problem.stairs, Stairs(0.01, 0.2)):
        p = problem.with_(stairs=stairs)
        full = body_clearance(robot, p, q, t)
        least, swing = least_body_clearance(robot, p, q, t)
        assert least == {k: float(np.nanmin(v)) for k, v in full.items()}
        np.testing.assert_array_equal(swing, full["swing tibia"])
    assert least["stance tibia"] < -0.05  # inside the wall of narrow treads


def test_point_distance_is_exact_on_a_flight_beyond_three_treads():
    st = Stairs(0.4, 0.2)
    # above tread 2 (0.6 .. 1.0 at z = 0.4): the old stairs had tread 1 going on at z = 0.2
    assert st.distance(np.array([0.8, 0.45])) == pytest.approx(0.05)
    assert st.distance(np.array([0.8, 0.3])) == pytest.approx(-0.1)  # inside tread 2
    # deep inside: the depth is the distance to the nearest air, not to one box's faces
    assert st.distance(np.array([0.3, 0.0])) == pytest.approx(-np.hypot(0.1, 0.0) - 0.0)
    assert st.distance(np.array([-2.0, -0.95])) == pytest.approx(0.05)  # tread -5 at z = -1


def test_narrow_treads_put_the_robot_inside_a_wall(robot):
    """A 1 cm tread under a 20 cm rise: the metric sees the stance leg inside the stairs."""
    problem = stair_problem(robot, rise=0.2, tread=0.4)
    narrow = problem.with_(stairs=Stairs(0.01, 0.2))
    q = np.array([problem.q_start])
    depth = body_clearance(robot, narrow, q)
    assert depth["stance tibia"][0] < -0.05
    # the same posture on the paper's stairs is clear of them (the feet stand on treads)
    clear = body_clearance(robot, problem, q)
    assert min(float(v[0]) for v in clear.values()) >= -1e-9
    assert clear["torso"][0] > 0.3


def test_stairs_the_robot_cannot_stand_on_are_refused(robot):
    with pytest.raises(InvalidArgumentError, match="cannot be stood on.*inside the stairs"):
        formulation_for(robot, stair_problem(robot, rise=0.2, tread=0.01))


def test_min_body_clearance_is_reported_and_counted_as_a_violation(robot):
    problem = stair_problem(robot, rise=0.2, tread=0.4)
    t = np.linspace(0.0, problem.duration, 41)
    s = t / problem.duration
    q = np.array(problem.q_start) + s[:, None] * (np.array(problem.q_end) - problem.q_start)
    dq = np.gradient(q, t, axis=0)
    ddq = np.gradient(dq, t, axis=0)
    m = metrics(robot, problem, t, q, dq, ddq)
    assert set(m["body_clearance"]) == {name for name, _, _ in BODY_SEGMENTS}
    # the straight line in q swings the foot through the stance tread's nosing
    assert m["min_body_clearance"] < 0 and m["min_body_clearance_segment"] == "swing tibia"
    assert m["violations"]["body"] == pytest.approx(-m["min_body_clearance"])
    assert m["max_violation"] > 1e-6


def test_body_rows_jacobian_matches_central_differences(robot):
    problem = ClimbProblem()
    form = formulation_for(robot, problem)
    x = np.asarray(_guess(form), dtype=float)
    x = x + np.random.default_rng(3).normal(0.0, 1e-2, x.shape)
    grid = np.linspace(0.0, problem.duration, 5)

    def rows(x, jac):
        s = form.samples(x, grid, jac=jac)
        dyn = Dynamics.along(robot, problem.stance, s, jac)
        return path_rows(robot, problem, s, dyn, ("body",), jac)

    r = rows(x, True)
    assert len(r.values) == 5 * 21 and set(r.kind) == {"body"}
    assert np.all(r.values < 0)  # the guess keeps the body clear of the stairs
    assert np.all(r.scale == problem.limits.clearance)  # the margin (0.02 m > 1 mm)
    h = 1e-6
    num = np.empty_like(r.jacobian)
    for i in range(len(x)):
        e = np.zeros_like(x)
        e[i] = h
        num[:, i] = (rows(x + e, False).values - rows(x - e, False).values) / (2 * h)
    np.testing.assert_allclose(r.jacobian, num, atol=1e-6 * max(1.0, np.abs(num).max()))


def _guess(form):
    from rabbit_pin.solver.starts import initial_guess

    return initial_guess(form)


def test_the_simulation_flags_a_body_segment_inside_the_stairs(robot):
    """The closed loop's scuff check covers every segment, not only the swing tibia."""
    from rabbit_pin.simulate import StepReport

    assert "min_body_clearance" in StepReport.__dataclass_fields__
    problem = stair_problem(robot, rise=0.2, tread=0.4)
    narrow = problem.with_(stairs=Stairs(0.05, 0.2))
    q = np.array([problem.q_start, problem.q_end])
    left = body_clearance(robot, narrow, q, stance="left")
    right = body_clearance(robot, narrow, q, stance="right")
    assert min(v.min() for v in left.values()) < -1e-3
    assert set(left) == set(right)


@pytest.mark.parametrize("st", [Stairs(0.4, 0.2), Stairs(0.1, 0.2), Stairs(0.4, -0.2)], ids=str)
def test_the_swing_tibia_rows_cover_the_whole_reachable_flight(robot, st):
    """The optimizer's boxes (treads -1, 0, 1 and the rest of the flight, flight_beyond) hold
    every point of the real stairs within the robot's reach: a point inside the stairs is
    inside one of them (the old three treads missed tread 2 and beyond)."""
    problem = ClimbProblem(stairs=st)
    far = flight_beyond(robot, problem)
    boxes = np.concatenate((st.boxes(), far))
    p = np.random.default_rng(5).uniform(-1.2, 1.2, (4000, 2))
    inside = st.distance(p) < -1e-9
    d = st.box_distances(p, boxes)[0].min(axis=1)
    assert inside.any() and np.all(d[inside] < 0)
    three = st.box_distances(p)[0].min(axis=1)
    if st.tread < 0.4:  # narrow treads: the three alone miss a part of the flight
        assert np.any(three[inside] > 0)
    # the far treads are the flight's others: none of -1, 0, 1 twice, none left out
    n = (len(body_flight(robot, problem)) - 1) // 2
    tops = [j * st.rise for j in range(-n, n + 1) if abs(j) > 1]
    np.testing.assert_allclose(far[:, 2], tops, atol=1e-15)


def test_the_swing_tibia_counts_strictly_between_lift_off_and_touch_down(robot):
    """With times given, the swing tibia (its foot on a tread at both ends) is NaN at and
    beyond lift-off and touch-down, and measured strictly between; the other segments
    everywhere. With no sample between the ends, or none at all, the least is 0.0."""
    problem = stair_problem(robot, rise=0.2, tread=0.4)
    T = problem.duration
    t = [-0.01, 0.0, 1e-9, 0.5 * T, T - 1e-9, T, T + 0.01]  # a list, as a caller may pass
    s = np.clip(np.array(t) / T, 0.0, 1.0)
    q = np.array(problem.q_start) + s[:, None] * (np.array(problem.q_end) - problem.q_start)
    d = body_clearance(robot, problem, q, t)
    ends = [0, 1, 5, 6]
    assert np.isnan(d["swing tibia"][ends]).all()
    assert np.isfinite(np.delete(d["swing tibia"], ends)).all()
    assert all(np.isfinite(v).all() for k, v in d.items() if k != "swing tibia")
    assert np.isfinite(body_clearance(robot, problem, q)["swing tibia"]).all()  # no times
    least, swing = least_body_clearance(robot, problem, q[[1, 5]], [0.0, T])
    assert least["swing tibia"] == 0.0 and np.isnan(swing).all()
    least, swing = least_body_clearance(robot, problem, np.zeros((0, 5)), np.zeros(0))
    assert least == {name: 0.0 for name, _, _ in BODY_SEGMENTS} and swing.shape == (0,)


@pytest.mark.parametrize("tread", [0.4, 0.1, 0.07])
def test_the_body_flight_reaches_beyond_the_farthest_body_point(robot, lopsided, tread):
    """The body rows' flight: its bounded treads reach beyond every point the body can reach
    from the stance foot (the stance leg, then the torso or the swing leg, whichever is
    longer), and only the outer two are unbounded."""
    for biped in (robot, lopsided):
        problem = ClimbProblem(stairs=Stairs(tread, 0.2))
        box = body_flight(biped, problem)
        leg = max(g.tibia_length + g.femur_length for g in biped.legs.values())
        reach = leg + max(biped.torso_length, leg)
        assert box[0, 0] == -np.inf and box[-1, 1] == np.inf
        assert np.isfinite(box[1:-1, :2]).all()
        assert box[1, 0] <= -reach and box[-2, 1] >= reach
        np.testing.assert_allclose(np.diff(box[:, 2]), 0.2)  # consecutive treads


@pytest.mark.parametrize(
    "stance, stairs", [("left", Stairs(0.4, 0.2)), ("right", Stairs(0.1, 0.05))], ids=str
)
def test_body_rows_are_each_points_distance_to_the_stairs(robot, lopsided, stance, stairs):
    """Each body row is -d / scale, d the exact distance of its point (at its fraction along
    its segment, in the problem's stance) to the whole flight, and each swing tibia row its
    point's distance to the treads beyond -1, 0, 1, for RABBIT and for a robot whose legs
    differ (a right stance on 10 cm treads); the Jacobian in q by central differences."""
    scale = 0.02
    for biped in (robot, lopsided):
        problem = SimpleNamespace(stairs=stairs, stance=stance)  # what body_rows reads
        q = np.array(TABLE2_START) + np.random.default_rng(7).normal(0.0, 0.3, (40, 5))
        rows = body_rows(biped, problem, rest_samples(q), True, scale)
        pts = biped.points(q, stance)
        ends = {name: (lo, hi) for name, lo, hi in BODY_SEGMENTS}
        parts = list(BODY_ROW_POINTS.items()) + [("swing tibia", TIBIA_POINTS)]
        assert len(rows) == len(parts)
        n = (len(body_flight(biped, problem)) - 1) // 2
        far = stairs.boxes(-n, n, unbounded=False)[[j + n for j in range(-n, n + 1) if abs(j) > 1]]
        checked = 0
        for (name, fractions), (values, _) in zip(parts, rows, strict=True):
            lo, hi = (pts[e] for e in ends[name])
            f = np.array(fractions)[None, :, None]
            pos = (lo[:, None] + f * (hi - lo)[:, None]).reshape(-1, 2)
            d = stairs.distance(pos) if name != "swing tibia" else outside_box_distance(pos, far)
            out = (stairs.distance(pos) > 1e-6) & (d > 1e-6)  # outside: the box distance is exact
            np.testing.assert_allclose(-values.reshape(-1)[out] * scale, d[out], atol=1e-12)
            checked += out.sum()
        assert checked > 500
    h = 1e-6
    for k in range(5):
        e = np.zeros(5)
        e[k] = h
        up, down = (
            body_rows(lopsided, problem, rest_samples(q + g * e), False, scale) for g in (1, -1)
        )
        for (_, jac), (vu, _), (vd, _) in zip(rows, up, down, strict=True):
            num = (vu - vd) / (2 * h)
            smooth = np.abs(num - jac[..., k]) < 1e-3  # off the kinks between nearest boxes
            assert smooth.mean() > 0.95
            np.testing.assert_allclose(jac[..., k][smooth], num[smooth], atol=1e-6)


def test_the_body_is_the_stance_legs_for_legs_that_differ(lopsided):
    """For a robot whose right tibia is 5 cm longer, body_clearance measures the segments of
    the stance it is given (else the problem's) and least_body_clearance those of the
    problem's stance: each segment's distance is that of its ends in that stance."""
    st = Stairs(0.4, 0.2)
    q = np.array(TABLE2_START) + np.random.default_rng(2).normal(0.0, 0.2, (30, 5))
    t = np.linspace(0.01, 0.5, 30)
    got = {}
    for stance in ("left", "right"):
        pts = lopsided.points(q, stance)
        want = {n: st.segment_clearance(pts[lo], pts[hi]) for n, lo, hi in BODY_SEGMENTS}
        problem = SimpleNamespace(stairs=st, stance=stance, duration=0.6)
        other = SimpleNamespace(stairs=st, stance={"left": "right", "right": "left"}[stance])
        other.duration = problem.duration
        given = body_clearance(lopsided, other, q, t, stance)
        for d in (body_clearance(lopsided, problem, q, t), given):
            for name in want:
                np.testing.assert_array_equal(d[name], want[name])
        least, _ = least_body_clearance(lopsided, problem, q, t)
        assert least == {name: float(v.min()) for name, v in want.items()}
        got[stance] = want
    assert np.all(np.abs(got["left"]["torso"] - got["right"]["torso"]) > 0.01)  # the hip's height
