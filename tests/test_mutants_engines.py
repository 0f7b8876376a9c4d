"""The formulations' free ends (bounds of the duration and of the foot offset, what a Solution
records of them, a warm start kept inside them), the stairs' and limits' small contracts, and
the simulators' argument checks (issue #30's hand-planted mutation pass; the comments name the
mutant each test was written against)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.formulations import formulation_for
from rabbit_pin.formulations.free_time import POSTURE_RULES
from rabbit_pin.formulations.phase_steps import MIN_SPAN

SMALL = {"samples": 7, "dense_factor": 2}


def _free(robot, **kw):
    return formulation_for(robot, rp.stair_problem(robot, **SMALL, **kw))


def _with_T(form, T):
    x = form.straight_line()
    x[form.ends.duration] = T
    assert form.ends.T(x) == pytest.approx(T)
    return x


def _worst_bound(form, x):
    G, h = form.linear_inequalities()
    return float((G @ x - h).max())


def test_free_duration_rows_hold_T_within_its_bounds(robot):
    """free_duration=(0.4, 0.6): the linear rows G x <= h hold for T in [0.4, 0.6] and are
    violated below 0.4 as above 0.6."""
    form = _free(robot, free_duration=(0.4, 0.6))
    for T in (0.4, 0.5, 0.6):
        assert _worst_bound(form, _with_T(form, T)) <= 1e-12
    for T in (0.35, 0.65):
        assert _worst_bound(form, _with_T(form, T)) > 0.0
    # E1 (the lower bound's sign lost: any T > 0 met it)


def test_free_foot_offset_rows_keep_the_foot_margin_inside_the_tread(robot):
    """The foot offset is bounded by tread / 2 - foot_margin: an offset half a margin short of
    the nosing is out of bounds, one two margins short is within."""
    form = _free(robot, free_posture=True)
    p = form.problem
    assert p.foot_margin > 0.0
    x = form.straight_line()
    for sign in (1.0, -1.0):
        x[form.ends.offset] = sign * (0.5 * p.stairs.tread - 0.5 * p.foot_margin)
        assert _worst_bound(form, x) > 0.0
        x[form.ends.offset] = sign * (0.5 * p.stairs.tread - 2.0 * p.foot_margin)
        assert _worst_bound(form, x) <= 1e-12
    # E2 (+ foot_margin: the foot allowed beyond the margin)


def test_the_recorded_duration_says_which_bound_it_ended_on(robot):
    """form.info (what a Solution records under solver.free): duration_on_bound "lower" at
    T = 0.4, "upper" at T = 0.6, None in between."""
    form = _free(robot, free_duration=(0.4, 0.6))
    on = {T: form.info(_with_T(form, T))["free"]["duration_on_bound"] for T in (0.4, 0.5, 0.6)}
    assert on == {0.4: "lower", 0.5: None, 0.6: "upper"}
    # E5 (the upper test beyond the bound)


def test_warm_start_keeps_a_neighbours_foot_offset_within_this_problems_bounds(robot):
    """A neighbour on 40 cm treads with its foot 12 cm from the middle, re-solved on 30 cm
    treads (|offset| <= 15 - 5 cm): the warm start's offset is clipped to 10 cm, inside every
    bound."""
    near = _free(robot, free_posture=True)
    x0 = near.straight_line()
    x0[near.ends.offset] = 0.12
    neighbour = SimpleNamespace(
        coefficients=near.coefficients(x0),
        basis=near.basis_description,
        problem=near.solved_problem(x0),
    )
    assert neighbour.problem.stairs.foot_offset == pytest.approx(0.12)
    form = _free(robot, free_posture=True, tread=0.3)
    x = form.warm_start(neighbour)
    half = 0.5 * 0.3 - form.problem.foot_margin
    assert x[form.ends.offset] == pytest.approx(half)
    assert _worst_bound(form, x) <= 1e-12
    # F3 (the neighbour's offset kept outside the bounds)


@pytest.mark.parametrize("rule", range(len(POSTURE_RULES)))
def test_posture_starts_are_distinct_when_the_problem_stands_as_a_rule(robot, rule):
    """A free posture's starts are the problem's posture and each posture rule's; a rule that
    gives the problem's own posture adds no second, identical start."""
    hip_back, lean, bend = POSTURE_RULES[rule]
    form = _free(robot, free_posture=True, hip_back=hip_back, torso_lean=lean, knee_bend=bend)
    starts = form.posture_starts()
    for i in range(len(starts)):
        for j in range(i):
            assert np.abs(starts[i] - starts[j]).max() > 1e-9, (i, j)
    # F4 (duplicate postures not skipped)


def test_the_phase_range_row_holds_a_range_above_min_span(robot):
    """The phase formulation with a free posture keeps theta- - theta+ above MIN_SPAN by a row
    MIN_SPAN - span <= 0 (the last inequality without free_duration): met, with its gradient
    -dspan, at a start whose range is far above MIN_SPAN."""
    form = _free(robot, zero_dynamics="exact", degree=5, hip_back=0.4, free_posture=True)
    x = form.straight_line(1.2)
    _, span, dspan = form.phase_range(x)
    assert span > MIN_SPAN
    v, J = form.inequalities(x)
    assert v[-1] == pytest.approx(MIN_SPAN - span)
    np.testing.assert_allclose(J[-1], -dspan)
    # PS1 (the row the wrong way round: a fine range violated it)
