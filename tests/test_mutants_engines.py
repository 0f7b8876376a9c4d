"""The formulations' free ends (bounds of the duration and of the foot offset, what a Solution
records of them, a warm start kept inside them), the stairs' and limits' small contracts, and
the simulators' argument checks (issue #30's hand-planted mutation pass; the comments name the
mutant each test was written against)."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.formulations import formulation_for
from rabbit_pin.formulations.free_time import POSTURE_RULES
from rabbit_pin.formulations.phase_steps import MIN_SPAN
from rabbit_pin.mujoco.steps import FLIGHT_TIME, FORCE_WINDOW, IMPACT_WINDOW
from rabbit_pin.simulate.rigid import MAX_PUSH, Simulator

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


# ------------------------------------------------------------- the simulators' arguments
@pytest.fixture(scope="module")
def climb(robot):
    """The default climb solved from its first start alone (a fraction of a second)."""
    sol = rp.solve(rp.stair_problem(robot), robot, starts=1, workers=1)
    assert sol.success, sol.message
    return sol


@pytest.mark.parametrize("mu", [0.0, -0.5, float("nan")])
def test_the_rigid_simulator_refuses_a_friction_that_holds_nothing(robot, climb, mu):
    """mu must be > 0 (inf: no friction limit); 0 would make every step slip at once."""
    with pytest.raises(rp.InvalidArgumentError, match="friction coefficient > 0"):
        Simulator(robot, climb, mu=mu)
    assert Simulator(robot, climb, mu=float("inf")).mu == float("inf")
    # R6 (mu = 0 accepted)


def test_the_rigid_simulator_takes_a_push_of_exactly_its_bound(robot, climb):
    """dq_push may be as large as MAX_PUSH on a rate (refused only beyond it)."""
    sim = Simulator(robot, climb)
    with pytest.raises(rp.InvalidArgumentError, match="dq_push"):
        sim.run(stairs=1, dq_push=[MAX_PUSH * 1.001, 0.0, 0.0, 0.0, 0.0])
    try:
        sim.run(stairs=1, dq_push=[MAX_PUSH, 0.0, 0.0, 0.0, 0.0])
    except rp.InvalidArgumentError as exc:  # pragma: no cover - the failure's message
        pytest.fail(f"a push of exactly MAX_PUSH refused: {exc}")
    except rp.RabbitPinError:  # the simulation may fail; the argument was taken
        pass
    # R3 (the bound made strict)


def test_mujoco_model_has_the_friction_asked_for(robot, climb):
    """MujocoSimulator(mu=0.3) builds its MuJoCo model with friction 0.3 (not the solution's
    mu); inf is refused (MuJoCo needs a finite coefficient)."""
    pytest.importorskip("mujoco")
    from rabbit_pin.mujoco.run import MujocoSimulator

    assert climb.problem.limits.mu != pytest.approx(0.3)
    sim = MujocoSimulator(robot, climb, stairs=1, mu=0.3)
    frictions = np.unique(sim.mj.m.geom_friction[:, 0])
    assert 0.3 in frictions and climb.problem.limits.mu not in frictions
    for bad in (float("inf"), 0.0, -1.0):
        with pytest.raises(rp.InvalidArgumentError, match="finite friction coefficient"):
            MujocoSimulator(robot, climb, stairs=1, mu=bad)
    # M1 (the solution's mu in the model), M7 (inf accepted)


def test_mujoco_cli_passes_mu_on(robot, climb, monkeypatch, capsys, tmp_path):
    """``simulate --engine mujoco --mu 0.3`` simulates with friction 0.3 and says so."""
    pytest.importorskip("mujoco")
    from rabbit_pin.mujoco import cli as mujoco_cli

    seen = {}

    class Stop(Exception):
        pass

    def fake(robot, sol, **kwargs):
        seen.update(kwargs)
        raise Stop

    monkeypatch.setattr(mujoco_cli, "simulate_mujoco", fake)
    args = SimpleNamespace(dir=str(tmp_path), stairs=1, perturb=0.0, omega=20.0,
                           torque_limit=None, mu=0.3, output=None)  # fmt: skip
    with pytest.raises(Stop):
        mujoco_cli.run_cli(args, robot, climb)
    assert seen["mu"] == 0.3
    assert "friction 0.3" in capsys.readouterr().out
    # M6 (--mu ignored)


# ------------------------------------------------------------- MuJoCo's step monitor
DT = 2e-4  # MuJoCo's physics step here: FORCE_WINDOW = 25 steps = 5 ms


def _monitor(forces, slide=0.0):
    """A StepMonitor fed ``forces`` (one per physics step) on a stance foot at the origin that
    slides ``slide`` m at the impact (and stays there); returns it and its finished report."""
    from rabbit_pin.mujoco.steps import MujocoStepReport, StepMonitor

    mon = StepMonitor(MujocoStepReport(0, "left"), np.zeros(2), DT, 0.02, 0.5)
    for k, F in enumerate(forces):
        mon.control(0.0, np.zeros(5), 0.0, np.zeros(4), np.zeros(4), 100.0)
        foot = np.array([slide if k > 0 else 0.0, 0.0])
        mon.stance_contact(np.zeros(5), foot, np.array(F), True)
        mon.advance()
    rep, _ = mon.finish(0.0, (np.zeros(7), np.zeros(7)), np.zeros(5), np.zeros(2), np.zeros(2))
    return mon, rep


def _steps_for(seconds):
    return int(round(seconds / DT)) + 1


def test_mujoco_friction_needed_counts_a_backward_force():
    """The friction needed is |F_x| / F_z: a stance force pushing backwards, (-30, 100) N, needs
    0.3, as forwards would; the impact's impulse of that direction gives an impact friction of
    0.3 too."""
    n = _steps_for(IMPACT_WINDOW) + 3 * FORCE_WINDOW
    _, rep = _monitor([(-30.0, 100.0)] * n)
    assert rep.max_friction == pytest.approx(0.3)
    assert rep.impact_friction == pytest.approx(0.3)
    assert rep.ending is None  # nothing ended the step
    # M2 (the monitor's friction without abs), M3 (the impact's without abs)


def test_mujoco_step_slips_when_the_foot_slides_during_the_impact():
    """A stance foot that slides 1 cm (> SLIP_DISTANCE) while landing has slipped: the step ends
    in "slip" even though it does not slide after the impact window."""
    n = _steps_for(IMPACT_WINDOW) + FORCE_WINDOW
    mon, rep = _monitor([(0.0, 100.0)] * n, slide=0.01)
    assert rep.impact_slide == pytest.approx(0.01)
    assert rep.stance_slide == 0.0
    assert rep.ending == "slip"
    # M4 (the impact window's slide ignored)


def test_mujoco_contact_with_no_force_is_lost():
    """After the impact window a stance force of exactly 0 (no contact) for FLIGHT_TIME ends the
    step in flight."""
    n_imp = _steps_for(IMPACT_WINDOW)
    forces = [(0.0, 100.0)] * n_imp + [(0.0, 0.0)] * (_steps_for(FLIGHT_TIME) + 5)
    _, rep = _monitor(forces)
    assert rep.ending == "flight"
    # M5 (only a pulling force counted as lost contact)


# ------------------------------------------------------------- the rigid simulator's verdicts
def _one_step(robot, sol, monkeypatch, impulse=None, rise=None, mu=None):
    """The rigid simulator's first step of ``sol``, its impact's impulse (as a function of the
    real one) and lift-off speed replaced if given."""
    if impulse is not None or rise is not None:
        real = robot.impact

        def impact(q, dq, stance="left"):
            imp = real(q, dq, stance)
            F = imp.impulse if impulse is None else np.asarray(impulse(imp.impulse), float)
            v = imp.liftoff_velocity if rise is None else np.array([0.0, rise])
            return dataclasses.replace(imp, impulse=F, liftoff_velocity=v)

        monkeypatch.setattr(robot, "impact", impact)
    reports = Simulator(robot, sol, mu=mu).run(stairs=1)[0]
    return reports[0]


def test_an_impulse_on_the_cones_edge_is_admissible(robot, climb, monkeypatch):
    """An impact whose impulse lies on the friction cone's edge to the last digits (|F_x| =
    mu F_z (1 + 1e-9), within the events' 1e-6 relative tolerance) and whose old stance foot
    rises is admissible; one 1 % outside the cone is not."""
    mu = climb.problem.limits.mu
    edge = _one_step(robot, climb, monkeypatch, lambda F: (mu * 5.0 * (1 + 1e-9), 5.0), rise=0.1)
    assert edge.touchdown and edge.valid_impact and edge.ending == "touchdown"
    out = _one_step(robot, climb, monkeypatch, lambda F: (mu * 5.0 * 1.01, 5.0), rise=0.1)
    assert not out.valid_impact and out.ending == "bad-impact"
    # R1 (no tolerance at the cone's edge)


def test_an_impact_whose_old_stance_foot_does_not_rise_is_inadmissible(robot, climb, monkeypatch):
    """An impulse well inside the cone, but the old stance foot pushed into the ground (its
    lift-off speed -0.1 m/s): no single support after the impact, the impact is refused."""
    rep = _one_step(robot, climb, monkeypatch, lambda F: (0.0, 5.0), rise=-0.1)
    assert rep.touchdown and not rep.valid_impact and rep.ending == "bad-impact"
    ok = _one_step(robot, climb, monkeypatch, lambda F: (0.0, 5.0), rise=0.1)
    assert ok.valid_impact
    # R2 (the lift-off check dropped)


def test_a_step_starting_outside_the_cone_backwards_slips_at_once(robot, climb):
    """The climb's first ground force points backwards (F_x < 0); with a friction coefficient
    below |F_x| / F_z the contact fails at t = 0: the step ends in a slip at once."""
    sim = Simulator(robot, climb)
    g0 = sim.grf(0.0, np.concatenate((climb.q[0], climb.dq[0])), climb.problem.stance)
    assert g0[0] < 0.0 < g0[1]
    rep = Simulator(robot, climb, mu=0.5 * abs(g0[0]) / g0[1]).run(stairs=1)[0][0]
    assert rep.ending == "slip" and rep.end_time == 0.0 and rep.slipped
    # R5 (abs of F_x dropped in the initial contact check)
