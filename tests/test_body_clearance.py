"""Issue #14: every body segment against the whole flight of stairs.

The exact segment distance (:meth:`Stairs.segment_clearance`) against dense sampling, the flight
(no tread left out, none unbounded), the body rows' Jacobian against central differences, the
``min_body_clearance`` metric and the refusal of stairs the robot cannot stand on.
"""

from __future__ import annotations

import numpy as np
import pytest

from rabbit_pin.body import BODY_SEGMENTS, body_clearance, least_body_clearance
from rabbit_pin.errors import InvalidArgumentError
from rabbit_pin.formulations import formulation_for
from rabbit_pin.limits import path_rows
from rabbit_pin.model import load_rabbit
from rabbit_pin.motion import Dynamics
from rabbit_pin.problem import ClimbProblem, stair_problem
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


@pytest.mark.parametrize("st", STAIRS, ids=str)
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
    from rabbit_pin.guess import initial_guess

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
    from rabbit_pin.body import flight_beyond

    problem = ClimbProblem(stairs=st)
    far, corners = flight_beyond(robot, problem)
    boxes = np.concatenate((st.boxes(), far))
    p = np.random.default_rng(5).uniform(-1.2, 1.2, (4000, 2))
    inside = st.distance(p) < -1e-9
    d = st.box_distances(p, boxes)[0].min(axis=1)
    assert inside.any() and np.all(d[inside] < 0)
    three = st.box_distances(p)[0].min(axis=1)
    if st.tread < 0.4:  # narrow treads: the three alone miss a part of the flight
        assert np.any(three[inside] > 0)
    # the far nosings are new edges, none of the three treads' own
    near = st.nosings()[0]
    assert not any(np.all(np.isclose(c, near), axis=1).any() for c in corners)
