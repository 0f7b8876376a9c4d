"""Stair geometry (``rabbit_pin.stairs``): signed distances, nosings, segment clearance."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp


def test_stairs_distance():
    st = rp.Stairs(0.4, 0.2)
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
    assert (
        len(rp.Stairs(0.4, 0.0).nosings()[0]) == 0 and len(rp.Stairs(0.4, -0.2).nosings()[0]) == 2
    )


def _point_to_segment(c: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance of the point c to each segment [a, b] (N, 2)."""
    ab = b - a
    s = np.clip(np.einsum("ni,ni->n", c - a, ab) / np.einsum("ni,ni->n", ab, ab), 0.0, 1.0)
    return np.linalg.norm(a + s[:, None] * ab - c, axis=1)


@pytest.mark.parametrize("rise", [0.2, -0.15])
def test_segment_clearance_is_exact_where_a_tibia_passes_a_nosing(rng, rise):
    """Segments (0.4 m, a tibia) that pass 0.05-5 mm outside a stair nosing: their distance to
    the stairs is the corner's distance to the segment (the closest point is between the
    segment's ends, where no sampling along it lands). Independent: for a segment outside a
    convex box the distance is attained at an end of the segment or at a corner of the box,
    so it is min(ends to the stairs, corners to the segment)."""
    st = rp.Stairs(0.4, rise)
    corners, inward = st.nosings()
    assert len(corners) == 2
    n = 400
    k = rng.integers(0, len(corners), n)
    c, into = corners[k], inward[k]
    out = -into  # the outward bisector, then turned by up to +-40 degrees
    phi = rng.uniform(-0.7, 0.7, n)
    cos, sin = np.cos(phi), np.sin(phi)
    normal = np.column_stack((cos * out[:, 0] - sin * out[:, 1], sin * out[:, 0] + cos * out[:, 1]))
    gap = 10.0 ** rng.uniform(-4.3, -2.3, n)  # 0.05 mm .. 5 mm
    foot = c + gap[:, None] * normal  # the segment's closest point to the corner
    along = np.column_stack((-normal[:, 1], normal[:, 0]))
    frac = rng.uniform(0.05, 0.95, n)  # where along the tibia it passes
    a = foot - 0.4 * frac[:, None] * along
    b = foot + 0.4 * (1.0 - frac)[:, None] * along
    s = np.linspace(0.0, 1.0, 2001)
    sampled = st.distance(a[:, None] + s[:, None] * (b - a)[:, None]).min(axis=1)
    keep = sampled > 0.0  # outside the stairs everywhere (no cut through another face)
    assert keep.sum() > n // 2
    a, b, gap, sampled = a[keep], b[keep], gap[keep], sampled[keep]
    all_corners = [(x, top) for lo, hi, top in st.boxes() for x in (lo, hi) if np.isfinite(x)]
    exact = np.minimum(st.distance(a), st.distance(b))
    for cc in all_corners:
        exact = np.minimum(exact, _point_to_segment(np.array(cc), a, b))
    got = st.segment_clearance(a, b)
    np.testing.assert_allclose(got, exact, rtol=0, atol=1e-9)
    assert np.all(got <= sampled + 1e-12)  # never more than any point of the segment
    assert np.all(got <= gap + 1e-9)  # and the pass by the nosing is seen
    # one segment at a time gives the same (the (..., 2) broadcasting)
    assert st.segment_clearance(a[0], b[0]) == pytest.approx(got[0], abs=1e-15)


def _random_segments(rng, n=300):
    a = rng.uniform([-0.6, -0.25], [0.6, 0.45], (n, 2))
    return a, a + rng.normal(0.0, 0.15, (n, 2))


def _sampled_clearance(st, a, b, n=4001):
    s = np.linspace(0.0, 1.0, n)
    return st.distance(a[:, None] + s[:, None] * (b - a)[:, None]).min(axis=1)


@pytest.mark.slow  # moved from the fast suite, see docs/testing.md
def test_segment_clearance_of_segments_outside_the_stairs(rng):
    """Random segments around the stance tread that stay outside the stairs: the exact
    distance never exceeds a 4001-point sampling of the segment and is within 1e-6 of it (the
    sampling's own error)."""
    st = rp.Stairs(0.4, 0.2)
    a, b = _random_segments(rng)
    sampled = _sampled_clearance(st, a, b)
    out = sampled > 0.0
    assert out.sum() > 100
    got = st.segment_clearance(a[out], b[out])
    assert np.all(got <= sampled[out] + 1e-12)
    np.testing.assert_allclose(got, sampled[out], rtol=0, atol=1e-6)


@pytest.mark.slow  # moved from the fast suite, see docs/testing.md
def test_segment_clearance_of_segments_through_the_stairs(rng):
    """Segments cutting into the stairs: the exact depth is never shallower than any sample
    and within the sampling's own error of the deepest of 4001 samples (the signed distance
    is 1-Lipschitz, so a sample is at most half a spacing from the minimum, in m). Before the
    candidates where two air columns' distances are equal were added, a cut was reported up
    to 2.4e-3 m too shallow, which this catches."""
    st = rp.Stairs(0.4, 0.2)
    a, b = _random_segments(rng)
    sampled = _sampled_clearance(st, a, b)
    cut = sampled <= 0.0
    got = st.segment_clearance(a[cut], b[cut])
    assert np.all(got <= sampled[cut] + 1e-12)
    half_spacing = 0.5 * np.linalg.norm(b[cut] - a[cut], axis=1) / 4000
    assert np.all(sampled[cut] - got <= half_spacing + 1e-12)


def test_stairs_reject_bad_sizes():
    for kwargs, match in (
        ({"tread": 0.0}, "tread=0.0; expected a positive width"),
        ({"tread": -0.4}, "tread=-0.4"),
        ({"rise": float("nan")}, "rise=nan is not finite"),
        ({"tread": float("inf")}, "tread=inf is not finite"),
    ):
        with pytest.raises(rp.InvalidArgumentError, match=match):
            rp.Stairs(**kwargs)


@pytest.mark.parametrize("rise", [0.2, -0.2, 0.05])
def test_nosings_and_their_inward_bisectors(rise):
    """A climb's nosings are the front edges of the stance tread and of the tread ahead, a
    descent's those of the tread behind and of the stance tread; each inward vector is the unit
    bisector into the solid (a step along it from the edge is inside, against it outside)."""
    st = rp.Stairs(0.4, rise)
    corners, inward = st.nosings()
    if rise > 0:
        np.testing.assert_allclose(corners, [[-0.2, 0.0], [0.2, rise]])
        np.testing.assert_allclose(inward, [[1.0, -1.0], [1.0, -1.0]] / np.sqrt(2.0))
    else:
        np.testing.assert_allclose(corners, [[-0.2, -rise], [0.2, 0.0]])
        np.testing.assert_allclose(inward, [[-1.0, -1.0], [-1.0, -1.0]] / np.sqrt(2.0))
    np.testing.assert_allclose(np.linalg.norm(inward, axis=1), 1.0)
    eps = 1e-3
    np.testing.assert_allclose(st.distance(corners + eps * inward), -eps / np.sqrt(2.0))
    np.testing.assert_allclose(st.distance(corners - eps * inward), eps)


def test_nosing_distances_and_gradients(rng):
    """Distance of each nosing to segments (the projection clipped to the segment's ends)
    against an independent point-to-segment distance, and the gradients against central
    differences, for segments whose closest point is an end or inside."""
    st = rp.Stairs(0.4, 0.2)
    corners, _ = st.nosings()
    a = rng.uniform([-0.6, -0.2], [0.6, 0.6], (200, 2))
    b = a + rng.normal(0.0, 0.3, (200, 2))
    d, da, db = st.nosing_distances(a, b)
    assert d.shape == (200, 2) and da.shape == db.shape == (200, 2, 2)
    for k, c in enumerate(corners):
        np.testing.assert_allclose(d[:, k], _point_to_segment(c, a, b), rtol=0, atol=1e-12)
    ab = b - a
    s = np.einsum("nci,ni->nc", corners[None] - a[:, None], ab) / np.sum(ab**2, axis=1)[:, None]
    assert (s < 0).any() and (s > 1).any() and ((s > 0) & (s < 1)).any()  # every case
    h = 1e-7
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        num_a = (st.nosing_distances(a + e, b)[0] - st.nosing_distances(a - e, b)[0]) / (2 * h)
        num_b = (st.nosing_distances(a, b + e)[0] - st.nosing_distances(a, b - e)[0]) / (2 * h)
        np.testing.assert_allclose(da[..., k], num_a, atol=1e-6)
        np.testing.assert_allclose(db[..., k], num_b, atol=1e-6)


@pytest.mark.slow  # moved from the fast suite, see docs/testing.md
def test_segment_clearance_sees_a_cut_through_a_tread(rng):
    """Segments that cut into the stairs have a negative clearance, at most the sampled one
    plus 3e-3 m (the current approximation inside a box, see the xfail test above) and never
    more than at their ends."""
    st = rp.Stairs(0.4, 0.2)
    a, b = _random_segments(rng)
    sampled = _sampled_clearance(st, a, b)
    cut = sampled < -1e-3
    assert cut.sum() > 50
    got = st.segment_clearance(a[cut], b[cut])
    assert np.all(got < 0.0)
    assert np.all(got <= np.minimum(st.distance(a[cut]), st.distance(b[cut])) + 1e-15)
    assert np.all(got - sampled[cut] <= 3e-3)


@pytest.mark.parametrize("rise", [0.2, -0.2])
def test_boxes_and_distances_of_a_climb_and_a_descent(rise):
    """The three tread boxes (the outer ones unbounded), and distances that only the right
    box bounds give: beside a riser, diagonally off a nosing (the corner's Euclidean
    distance), above the far treads."""
    st = rp.Stairs(0.4, rise)
    np.testing.assert_array_equal(
        st.boxes(), [[-np.inf, -0.2, -rise], [-0.2, 0.2, 0.0], [0.2, np.inf, rise]]
    )
    h = abs(rise)
    if rise > 0:  # the nosing ahead is (0.2, h), the one of the stance tread (-0.2, 0)
        pts = [[0.1, h + 0.1], [-0.3, 0.1], [0.15, 0.1], [2.0, h + 0.05], [-2.0, -h + 0.05]]
        want = [np.hypot(0.1, 0.1), np.hypot(0.1, 0.1), 0.05, 0.05, 0.05]
    else:  # the nosings are (-0.2, h) behind and (0.2, 0)
        pts = [[-0.1, h + 0.1], [0.3, 0.1], [-0.15, 0.1], [-2.0, h + 0.05], [2.0, -h + 0.05]]
        want = [np.hypot(0.1, 0.1), np.hypot(0.1, 0.1), 0.05, 0.05, 0.05]
    # the optimizer's three boxes (outer ones unbounded) give every distance ...
    got = st.box_distances(np.array(pts))[0].min(axis=-1)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # ... and the whole flight the same near the stance tread (far away, its other treads)
    np.testing.assert_allclose(st.distance(np.array(pts[:3])), want[:3], rtol=0, atol=1e-12)


@pytest.mark.parametrize("rise", [0.2, -0.15, 0.0])
def test_profile_is_the_polyline_of_the_tread_edges(rise):
    """The plotted surface: both edges of every tread first .. last in x order at its height,
    from ``margin`` behind the first tread to ``margin`` beyond the last."""
    st = rp.Stairs(0.4, rise)
    want = [(-0.6 - 0.3, -rise), (-0.6, -rise), (-0.2, -rise), (-0.2, 0.0), (0.2, 0.0)]
    want += [(0.2, rise), (0.6, rise), (0.6 + 0.3, rise)]
    np.testing.assert_allclose(st.profile(), want, rtol=0, atol=1e-15)
    got = st.profile(margin=0.05, first=-2, last=3)
    want = [(-1.0 - 0.05, -2 * rise)]
    for j in range(-2, 4):
        want += [((j - 0.5) * 0.4, j * rise), ((j + 0.5) * 0.4, j * rise)]
    want.append((1.4 + 0.05, 3 * rise))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)


def test_distances_and_clearances_keep_the_shape_of_their_points():
    """(..., 2) points or ends give (...,) values, empty batches included."""
    st = rp.Stairs(0.4, 0.2)
    assert st.distance(np.zeros((2, 0, 2))).shape == (2, 0)
    assert st.segment_clearance(np.zeros((2, 0, 2)), np.zeros((2, 0, 2))).shape == (2, 0)
    rng = np.random.default_rng(5)
    a = rng.uniform(-0.5, 0.5, (3, 4, 2))
    b = a + rng.normal(0.0, 0.1, (3, 4, 2))
    d = st.distance(a)
    assert d.shape == (3, 4)
    np.testing.assert_array_equal(d.ravel(), st.distance(a.reshape(-1, 2)))
    c = st.segment_clearance(a, b)
    assert c.shape == (3, 4)
    np.testing.assert_array_equal(
        c.ravel(), st.segment_clearance(a.reshape(-1, 2), b.reshape(-1, 2))
    )
    assert st.segment_clearance(a[0, 0], b).shape == (3, 4)  # one end broadcast


@pytest.mark.parametrize("rise", [0.2, -0.15, 0.0])
def test_the_reach_bounds_the_distance_and_the_flight_holds_the_nearer_treads(rise):
    """reach(p) is at least p's distance to the surface (on it, at the nosings, inside and
    far above); no tread outside ``flight`` is nearer to a point than the surface is."""
    st = rp.Stairs(0.4, rise)
    rng = np.random.default_rng(11)
    p = np.concatenate(
        (
            rng.uniform([-1.0, -0.6], [1.0, 0.6], (400, 2)),
            st.profile(first=-3, last=3),  # on the surface: distance 0
            [[0.0, 0.0], [0.0, 3.0], [0.0, -3.0]],
        )
    )
    assert np.all(st.reach(p) >= np.abs(st.distance(p)) - 1e-15)
    for q in p[::7]:
        first, last = st.flight(q)
        assert (first - 0.5) * 0.4 <= q[0] <= (last + 0.5) * 0.4  # over its own tread
        far = st.boxes(first - 8, first - 1, unbounded=False)
        far = np.concatenate((far, st.boxes(last + 1, last + 8, unbounded=False)))
        assert np.all(st.box_distances(q, far)[0] >= abs(st.distance(q)) - 1e-15)


def test_nosings_of_given_boxes():
    """The exposed edges of the boxes given, not of the default three: on a climb over
    treads -2 .. 2 the front edge of every tread but the first."""
    st = rp.Stairs(0.4, 0.2)
    corners, inward = st.nosings(st.boxes(-2, 2, unbounded=False))
    np.testing.assert_allclose(corners, [[(j - 0.5) * 0.4, j * 0.2] for j in range(-1, 3)])
    np.testing.assert_allclose(inward, np.tile([1.0, -1.0], (4, 1)) / np.sqrt(2.0))


def test_the_least_segment_clearance_keeps_a_segment_whose_least_is_between_its_points():
    """A segment through four tread boxes along the stairs' slope, z = x / 2 from (-0.8, -0.4)
    to (0.8, 0.4): its points at every eighth of it are on the surface (distance 0), but it
    dips 1/15 m into each box between them (in box 1 the depth min(x - 0.2, 0.2 - z) is
    largest at x = 0.2 + 1/15). With a point 0.03 m deep, the least is the segment's -1/15,
    not the point's -0.03: a bound by the sampled values only would drop the segment."""
    st = rp.Stairs(0.4, 0.2)
    a = np.array([[-0.8, -0.4], [0.0, -0.03]])
    b = np.array([[0.8, 0.4], [0.0, -0.03]])
    f = np.linspace(0.0, 1.0, 9)
    np.testing.assert_allclose(st.distance(a[0] + f[:, None] * (b[0] - a[0])), 0.0, atol=1e-15)
    assert st.distance(a[1]) == pytest.approx(-0.03, abs=1e-15)
    assert st.least_segment_clearance(a, b) == pytest.approx(-1.0 / 15.0, abs=1e-12)
