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
