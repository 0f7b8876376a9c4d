"""Free ends (issue #30's mutation pass): what the planted mistakes that survived the fast suite
showed untested in the free ends' rows, starts and reports. Each test names the mistake it
catches; all are fast (small grids, no solve)."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.formulations import formulation_for

#: Small grids: the rows' layout does not depend on them.
SMALL = {"samples": 7, "dense_factor": 2}


def _form(robot, **kw):
    return formulation_for(robot, rp.stair_problem(robot, **kw, **SMALL))


@pytest.mark.parametrize("periodic", [False, True])
def test_a_free_duration_is_held_within_both_its_bounds(robot, periodic):
    """The time polynomial's duration rows (linear, G x <= h) hold exactly for T in [lo, hi]
    and are violated, by (lo - T) / hi or (T - hi) / hi, outside (a sign of lo lost in h let
    any T > -lo pass)."""
    kw = dict(periodic=True, degree=5, hip_back=0.4, free_posture=True) if periodic else {}
    lo, hi = 0.4, 0.6
    form = _form(robot, free_duration=(lo, hi), **kw)
    G, h = form.linear_inequalities()
    rows = G[:, form.ends.duration] != 0.0
    assert rows.sum() == 2
    x = form.straight_line()
    for T in (0.3, 0.399, 0.4, 0.5, 0.6, 0.601, 0.7):
        x[form.ends.duration] = T
        values = (G @ x - h)[rows]
        np.testing.assert_allclose(np.sort(values), np.sort([(T - hi) / hi, (lo - T) / hi]))
        assert (values.max() <= 1e-15) == (lo <= T <= hi)
