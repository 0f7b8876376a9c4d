"""Unilateral stance contact in the closed-loop simulator: a step ends where the contact fails."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.body import body_clearance
from rabbit_pin.cli import main
from rabbit_pin.errors import InvalidArgumentError
from rabbit_pin.simulate import Simulator


@pytest.fixture(scope="module")
def periodic(tmp_path_factory):
    """The quickest feasible gait: periodic, time polynomials (about 3 s)."""
    out = tmp_path_factory.mktemp("periodic")
    args = ["climb", "--periodic", "--hip-back", "0.4", "--degree", "6", "--solver", "SLSQP"]
    assert main([*args, "--output", str(out), "-q", "--no-figures"]) == 0
    return out, rp.Solution.load(out)


@pytest.fixture(scope="module")
def robot():
    return rp.load_rabbit()


def test_the_planned_step_touches_down_with_the_contact_held(robot, periodic):
    sim = Simulator(robot, periodic[1])
    reports, samples, states = sim.run(2)
    assert [r.ending for r in reports] == ["touchdown", "touchdown"]
    assert all(r.ok for r in reports) and len(states) == 3
    r = reports[0]
    assert r.end_time == pytest.approx(r.touchdown_time) == pytest.approx(0.5, abs=1e-3)
    assert len(r.end_state) == 10 and r.end_grf[1] > 0.0


def test_a_push_that_unloads_the_foot_ends_the_step_and_the_run(robot, periodic):
    """A +1 rad/s push unloads the stance foot. Even with friction unlimited in practice
    (mu = 1000), the step ends where F_z reaches 0: the run stops at that step, and no state
    beyond it is integrated with the foot pinned."""
    sim = Simulator(robot, periodic[1])
    sim.mu = 1000.0
    reports, samples, states = sim.run(5, np.array([1.0, 0, 0, 0, 0]))
    assert len(reports) == 1 and len(states) == 1
    r = reports[0]
    assert r.ending in ("flight", "slip") and not r.ok and r.slipped
    assert 0.0 < r.end_time < 0.5 and not r.touchdown
    assert 0.0 <= r.end_grf[1] < 1.0  # the foot is (all but) unloaded
    assert samples[0]["t"][-1] == pytest.approx(r.end_time)
    assert np.allclose(samples[0]["q"][-1], r.end_state[:5])
    # the pinned model would have needed a pulling ground a little later
    x = np.array(r.end_state)
    later = x + 0.005 * sim.rhs(r.end_time, x, "left")
    assert sim.grf(r.end_time + 0.005, later, "left")[1] < 0.0


def test_the_friction_cone_ends_a_step_as_a_slip(robot, periodic, tmp_path, capsys):
    """With mu 0.69 (the solution's), the same push first needs more friction than that."""
    sol_dir, sol = periodic
    assert main(["simulate", str(sol_dir), "--stairs", "3", "--perturb", "1.0",
                 "--no-poincare", "-o", str(tmp_path)]) == 2  # fmt: skip
    out = capsys.readouterr().out
    assert "slip" in out and "the run stops there" in out
    import json

    data = json.loads((tmp_path / "simulation.json").read_text())
    (step,) = data["steps"]
    assert step["ending"] == "slip" and not step["ok"]
    fx, fz = step["end_grf"]
    assert abs(fx) == pytest.approx(sol.problem.limits.mu * fz, rel=1e-6)


@pytest.mark.parametrize(
    ("fields", "ok", "flags"),
    [
        ({"ending": "touchdown", "valid_impact": True}, True, []),
        ({"ending": "touchdown", "valid_impact": True, "saturated": True}, True, ["saturated"]),
        ({"ending": "touchdown", "valid_impact": False}, False, []),
        ({"ending": "bad-impact", "valid_impact": False}, False, ["bad-impact"]),
        ({"ending": "bad-impact", "valid_impact": True}, False, ["bad-impact"]),
        ({"ending": "touchdown", "valid_impact": True, "scuffed": True}, False, ["scuff"]),
        ({"ending": "touchdown", "valid_impact": True, "slipped": True}, False, ["slip"]),
        ({"ending": "slip", "slipped": True}, False, ["slip"]),
        ({"ending": "slip"}, False, ["slip"]),
        ({"ending": "flight", "slipped": True}, False, ["flight"]),
        ({"ending": "flight"}, False, ["flight"]),
        ({}, False, ["no-touchdown"]),
        ({"scuffed": True, "saturated": True}, False, ["no-touchdown", "scuff", "saturated"]),
    ],
)
def test_a_step_is_clean_only_when_it_touches_down_admissibly(fields, ok, flags):
    """StepReport.ok and .flags for each way a step can end: clean only for a touch-down with
    an admissible impact and neither a scuff nor a slip; a flight is not also a slip;
    saturation is notable but not a failure; a step ends "no-touchdown" unless told."""
    rep = rp.simulate.StepReport(step=0, stance="left", touchdown=True, **fields)
    assert rep.ok is ok
    assert rep.flags == flags


def test_a_contact_that_fails_at_lift_off_ends_the_step_at_once(robot, periodic):
    """With almost no friction (mu = 1e-3) the planned lift-off already needs more than the
    cone gives, and after a +6 rad/s push on dq1 the ground would have to pull (F_z < 0): the
    step ends at t = 0 as a slip or a flight, with the lift-off state as its only sample, the
    step's index and stance, no touch-down and no next state."""
    sol = periodic[1]
    push = np.array([6.0, 0.0, 0.0, 0.0, 0.0])
    for mu, dq0, ending in ((1e-3, sol.dq[0], "slip"), (None, sol.dq[0] + push, "flight")):
        sim = Simulator(robot, sol, mu=mu)
        x0 = np.concatenate((sol.q[0], dq0))
        fx, fz = sim.grf(0.0, x0, "left")
        assert (fz <= 0.0) == (ending == "flight") and abs(fx) > sim.mu * fz
        ts, xs, rep, nxt = sim.step(sol.q[0], dq0, "left", index=3)
        assert nxt is None and rep.ending == ending and rep.slipped and not rep.ok
        assert rep.step == 3 and rep.stance == "left" and not rep.touchdown
        assert rep.end_time == 0.0 and np.array_equal(ts, [0.0])
        np.testing.assert_array_equal(xs, [x0])
        assert rep.end_grf == pytest.approx([fx, fz])


def test_the_friction_a_step_reports_is_the_most_its_samples_need(robot, periodic):
    """``max_friction`` is the largest |F_x| / F_z of the closed loop's contact force (here
    from its forward dynamics) over the step's samples: within mu for the planned step, mu
    itself where a step ends in a slip, even as the foot unloads (mu = 1000, a +1 rad/s push:
    F_z below 1 N at the end), and inf where the ground never pushes (a +6 rad/s push)."""
    sol = periodic[1]
    sim = Simulator(robot, sol)
    ts, xs, rep, _ = sim.step(sol.q[0], sol.dq[0], "left")
    fx, fz = np.array([sim.grf(t, x, "left") for t, x in zip(ts, xs, strict=True)]).T
    assert rep.ok and fz.min() > 0.0
    assert rep.max_friction == pytest.approx(np.max(np.abs(fx) / fz), rel=1e-6)
    assert rep.max_friction <= sim.mu
    sim = Simulator(robot, sol, mu=1000.0)
    ts, xs, rep, _ = sim.step(sol.q[0], sol.dq[0] + np.array([1.0, 0, 0, 0, 0]), "left")
    assert rep.ending == "slip" and 0.0 < rep.end_grf[1] < 1.0
    assert rep.max_friction == pytest.approx(1000.0, rel=1e-6)
    ts, xs, rep, _ = sim.step(sol.q[0], sol.dq[0] + np.array([6.0, 0, 0, 0, 0]), "left")
    assert rep.ending == "flight" and rep.min_fz < 0.0
    assert rep.max_friction == float("inf")


def test_a_steps_report_is_what_its_samples_show(robot, periodic):
    """The planned step tracks its plan: its least F_z is the least of the closed loop's
    contact forces at its samples, its torques stay within the limit unsaturated, and its swing
    tibia clears the stairs by the planned margin away from lift-off and touch-down (the plan's
    own least clearance). With the torque limit cut to 50 N m the controller saturates: the
    report says so and its largest torque is that limit, its tracking error is the largest
    |y| (angles) of the outputs at its samples, and a step that did not touch down has no
    touch-down time."""
    sol = periodic[1]
    sim = Simulator(robot, sol)
    ts, xs, rep, _ = sim.step(sol.q[0], sol.dq[0], "left")
    fz = np.array([sim.grf(t, x, "left")[1] for t, x in zip(ts, xs, strict=True)])
    assert rep.ok and rep.min_fz == pytest.approx(fz.min(), rel=1e-6)
    assert 0.0 < rep.max_torque <= sim.limit and rep.saturated is False
    assert rep.min_clearance == pytest.approx(sol.metrics["min_clearance"], abs=1e-4)
    sim = Simulator(robot, sol, torque_limit=50.0)
    ts, xs, rep, _ = sim.step(sol.q[0], sol.dq[0], "left")
    assert rep.saturated is True and "saturated" in rep.flags
    assert rep.max_torque == pytest.approx(50.0)
    y = [np.abs(sim.ref.outputs(t, x[:5], x[5:])[0]).max() for t, x in zip(ts, xs, strict=True)]
    assert rep.max_tracking_error == pytest.approx(max(y)) and rep.max_tracking_error > 1e-3
    assert not rep.touchdown and np.isnan(rep.touchdown_time)


def test_saturation_is_a_torque_beyond_the_limit(robot, periodic):
    """The planned step's torques, under a limit just above their peak, are the same
    unsaturated torques; under a limit 10 % below the peak, the step is saturated."""
    sol = periodic[1]
    peak = Simulator(robot, sol).step(sol.q[0], sol.dq[0], "left")[2].max_torque
    for factor, saturated in ((1.0 + 1e-4, False), (0.9, True)):
        sim = Simulator(robot, sol, torque_limit=factor * peak)
        rep = sim.step(sol.q[0], sol.dq[0], "left")[2]
        assert rep.saturated is saturated and ("saturated" in rep.flags) is saturated
        assert rep.max_torque == pytest.approx(min(peak, sim.limit), rel=1e-9)


def test_a_push_into_the_stairs_is_a_scuff(robot, periodic):
    """Pushes on dq3 (mu 10 and a 1000 N m limit, so the contact and the torques hold): -4
    rad/s drives the swing femur 2 cm into the stairs while the swing tibia stays within a
    millimetre of them away from the step's ends; -2 rad/s drives the swing tibia 2 cm in and
    still touches down; +2 rad/s brushes the stairs (under a millimetre in), which is no
    scuff. The least body clearance is the deepest of them."""
    sol = periodic[1]
    sim = Simulator(robot, sol, mu=10.0, torque_limit=1e3)

    def pushed(rate):
        ts, xs, rep, _ = sim.step(sol.q[0], sol.dq[0] + np.array([0, 0, rate, 0, 0]), "left")
        return rep, body_clearance(robot, sol.problem, xs[:, :5], stance="left")

    rep, body = pushed(-4.0)
    assert rep.scuffed and "scuff" in rep.flags and not rep.ok
    assert abs(rep.min_clearance) < 1e-3 and body["swing femur"].min() < -0.01
    assert rep.min_body_clearance == pytest.approx(body["swing femur"].min())
    rep, body = pushed(-2.0)
    assert rep.ending == "touchdown" and rep.scuffed and "scuff" in rep.flags and not rep.ok
    assert rep.min_clearance < -0.01 and rep.min_body_clearance == rep.min_clearance
    rep, body = pushed(2.0)
    assert -1e-3 < rep.min_clearance < 0.0 and not rep.scuffed and "scuff" not in rep.flags


def _relabel(v: np.ndarray) -> np.ndarray:
    """The legs' swap of CONVENTIONS.md, on q or dq: (phi5, q5, -q4, -q3, q2)."""
    phi5 = v[0] - v[1] - v[2] - v[3] + v[4]
    return np.array([phi5, v[4], -v[3], -v[2], v[1]])


def test_a_run_chains_each_steps_impact_into_the_next_step(robot, periodic, ref):
    """Three planned steps: each starts where the last ended, at the independent model's
    impact of its end state relabeled (the legs swap, so the stance alternates), its times
    continue the last step's, its stance foot is where the last swing foot landed (one
    stair up and ahead each step), its report's impulse and lift-off speed are that
    model's; progress is told after each step. The return map of a post-impact state is
    the next one, and the periodic plan is (nearly) its fixed point."""
    sol = periodic[1]
    sim = Simulator(robot, sol)
    calls = []
    reports, samples, states = sim.run(3, progress=lambda k, n: calls.append((k, n)))
    assert calls == [(1, 3), (2, 3), (3, 3)]
    assert [r.step for r in reports] == [0, 1, 2] and all(r.ok for r in reports)
    stances = ["left", "right", "left"]
    assert [r.stance for r in reports] == [s["stance"] for s in samples] == stances
    assert len(states) == 4
    np.testing.assert_array_equal(states[0][0], sol.q[0])
    np.testing.assert_array_equal(states[0][1], sol.dq[0])
    foot = np.zeros(2)
    assert samples[0]["t"][0] == 0.0
    for k, (rep, smp) in enumerate(zip(reports, samples, strict=True)):
        np.testing.assert_allclose(smp["foot"], foot, atol=1e-12)
        np.testing.assert_allclose(foot, [0.4 * k, 0.2 * k], atol=1e-3 * (k + 1))
        np.testing.assert_allclose(smp["q"][0], states[k][0], atol=1e-12)
        assert smp["t"][-1] - smp["t"][0] == pytest.approx(rep.touchdown_time, abs=1e-12)
        if k:
            assert smp["t"][0] == samples[k - 1]["t"][-1]
        foot = foot + np.array(rep.touchdown_position)
        x = np.array(rep.end_state)
        dq7, impulse = ref.impact(x[:5], x[5:])
        np.testing.assert_allclose(states[k + 1][0], _relabel(x[:5]), atol=1e-9)
        np.testing.assert_allclose(states[k + 1][1], _relabel(dq7[2:]), atol=1e-7)
        (fx, fz), lift = impulse, dq7[1]  # the old stance foot's vertical speed after it
        assert rep.impact_normal == pytest.approx(fz, rel=1e-7)
        assert rep.impact_friction == pytest.approx(abs(fx) / fz, rel=1e-6)
        assert rep.liftoff_speed == pytest.approx(lift, rel=1e-6)
        assert rep.valid_impact is bool(fz > 0 and abs(fx) <= sim.mu * fz and lift > 0)
        x_next = sim.return_map(np.concatenate(states[k]), rep.stance)
        np.testing.assert_array_equal(x_next, np.concatenate(states[k + 1]))
    assert np.abs(np.concatenate(states[1]) - np.concatenate(states[0])).max() < 5e-3
    push = [6.0, 0.0, 0.0, 0.0, 0.0]  # no touch-down: the ground would have to pull
    assert sim.return_map(np.concatenate((sol.q[0], sol.dq[0] + push)), "left") is None


def test_a_run_starts_from_the_plan_plus_the_push_and_refuses_nonsense(robot, periodic):
    """dq_push (any sequence of 5 finite rates) adds to the plan's start; a run of stairs
    that is not an integer >= 1, or a push that is not 5 finite rates, is refused."""
    sol = periodic[1]
    sim = Simulator(robot, sol)
    push = [0.0, 0.0, 0.0, 0.0, 0.05]
    reports, samples, states = sim.run(1, push)
    assert len(reports) == len(samples) == 1 and reports[0].ok and len(states) == 2
    np.testing.assert_array_equal(states[0][0], sol.q[0])
    np.testing.assert_array_equal(states[0][1], sol.dq[0] + push)
    assert samples[0]["q"][0] == pytest.approx(sol.q[0].tolist(), abs=0)
    for bad in (0, -1, True, 1.0, "2", None):
        with pytest.raises(InvalidArgumentError, match=f"^stairs={bad!r}; expected an integer"):
            sim.run(bad)
    for bad in ([0.0] * 4, [0.0] * 6, [np.nan, 0, 0, 0, 0], [0, 0, np.inf, 0, 0]):
        with pytest.raises(InvalidArgumentError, match=r"^dq_push=\[.*\]; expected 5 finite"):
            sim.run(1, bad)


def test_the_closed_loop_makes_each_output_a_critically_damped_error(robot, periodic, ref):
    """Input-output linearization with PD gains (omega^2, 2 omega): unsaturated, every output
    obeys y'' = -omega^2 y - 2 omega y', so after a push d on the actuated rates at lift-off
    (y(0) = 0, y'(0) = d) it is y(t) = d t exp(-omega t) up to T. At each sample the accelerations
    are the independent model's forward dynamics under (0, u), u the controller's torques,
    and the contact force is that model's (F = m a_com - m g) along them."""
    sol = periodic[1]
    omega = 15.0
    sim = Simulator(robot, sol, omega=omega, mu=10.0, torque_limit=1e3)
    push = np.array([0.0, 0.3, -0.2, 0.25, -0.3])
    ts, xs, rep, _ = sim.step(sol.q[0], sol.dq[0] + push, "left")
    assert rep.touchdown and not rep.saturated
    y = np.array([sim.ref.outputs(t, x[:5], x[5:])[0] for t, x in zip(ts, xs, strict=True)])
    plan = ts <= sol.problem.duration  # beyond T the reference holds its last posture
    t = ts[plan][:, None]
    np.testing.assert_allclose(y[plan], push[1:] * t * np.exp(-omega * t), rtol=0, atol=1e-6)
    assert np.abs(y).max() > 5e-3  # the push did move the outputs
    for t, x in zip(ts[::15], xs[::15], strict=True):
        q, dq = x[:5], x[5:]
        M, H = ref.mass_matrix(q), ref.bias(q, dq)
        u = sim.control(t, q, dq, M, H)
        dx = sim.rhs(t, x, "left")
        np.testing.assert_allclose(dx[:5], dq, rtol=0, atol=0)
        np.testing.assert_allclose(dx[5:], ref.forward_dynamics(q, dq, np.r_[0.0, u]), atol=1e-8)
        yt, dy, L, extra = sim.ref.outputs(t, q, dq)
        np.testing.assert_allclose(L @ dx[5:] + extra, -(omega**2) * yt - 2 * omega * dy,
                                   atol=1e-7)  # fmt: skip
        np.testing.assert_allclose(sim.grf(t, x, "left"), ref.grf(q, dq, dx[5:]), atol=1e-7)


def test_a_contact_that_fails_early_in_the_step_ends_it_there(robot, periodic):
    """A +3 rad/s push on dq1 (mu = 1000) unloads the foot within the first half of the step
    (before touch-down is looked for): the step ends there as a slip, |F_x| = mu F_z, its
    samples the closed loop's (an independent 1e-12 integration) up to that instant, to the
    simulator's own tolerance (1e-8), and its last sample the end state."""
    from scipy.integrate import solve_ivp

    from rabbit_pin.simulate import ARM_FRACTION

    sol = periodic[1]
    sim = Simulator(robot, sol, mu=1000.0)
    dq0 = sol.dq[0] + np.array([3.0, 0.0, 0.0, 0.0, 0.0])
    ts, xs, rep, nxt = sim.step(sol.q[0], dq0, "left")
    assert rep.ending == "slip" and rep.slipped and nxt is None and not rep.touchdown
    assert 0.0 < rep.end_time < ARM_FRACTION * sol.problem.duration
    fx, fz = rep.end_grf
    assert 0.0 < fz and abs(fx) == pytest.approx(1000.0 * fz, rel=1e-6)
    assert ts[0] == 0.0 and ts[-1] == rep.end_time and len(ts) > 2
    np.testing.assert_array_equal(xs[-1], rep.end_state)
    x0 = np.concatenate((sol.q[0], dq0))
    fine = solve_ivp(lambda t, x: sim.rhs(t, x, "left"), (0.0, ts[-1]), x0, method="DOP853",
                     rtol=1e-12, atol=1e-12, t_eval=ts)  # fmt: skip
    assert np.abs(fine.y.T - xs).max() < 1e-8


def test_a_barely_loaded_foot_still_holds_at_lift_off(robot, periodic):
    """At a lift-off state with F_z = 0.5 N (a push on dq1 found by root finding) the contact
    holds if the friction cone does (mu = 1000): the step goes on until the cone fails, a
    slip just after lift-off, not at t = 0. With mu = 1e-3 it fails at once, and since the
    ground still pushes (F_z > 0) that is a slip, not a flight."""
    from scipy.optimize import brentq

    sol = periodic[1]
    sim = Simulator(robot, sol, mu=1000.0)

    def start(p):
        return np.concatenate((sol.q[0], sol.dq[0] + np.array([p, 0.0, 0.0, 0.0, 0.0])))

    p = brentq(lambda p: sim.grf(0.0, start(p), "left")[1] - 0.5, 3.0, 6.0, xtol=1e-12)
    fx, fz = sim.grf(0.0, start(p), "left")
    assert fz == pytest.approx(0.5, abs=1e-6) and abs(fx) < 1000.0 * fz
    rep = sim.step(sol.q[0], start(p)[5:], "left")[2]
    assert rep.ending == "slip" and rep.end_time > 0.0
    rep = Simulator(robot, sol, mu=1e-3).step(sol.q[0], start(p)[5:], "left")[2]
    assert rep.ending == "slip" and rep.end_time == 0.0
    # with no friction limit the foot lifts within 1/60 of t_arm: the step's two samples
    from rabbit_pin.simulate import ARM_FRACTION

    ts, _, rep, _ = Simulator(robot, sol, mu=np.inf).step(sol.q[0], start(p)[5:], "left")
    assert rep.ending == "flight" and 0.0 < rep.end_time < ARM_FRACTION * sol.problem.duration / 60
    np.testing.assert_array_equal(ts, [0.0, rep.end_time])


def test_a_step_that_never_reaches_the_next_tread_ends_at_the_time_limit(robot, periodic):
    """With the next tread out of reach (its rise set to 0.5 m after planning) and the contact
    and the torques holding (mu 1000, 1000 N m), the swing foot never touches down: the step
    ends "no-touchdown" at MAX_STEP_FACTOR nominal durations, with no next state. Its samples
    are the closed loop's (an independent 1e-12 integration) over those 1.5 s of a robot
    driven by up to 1000 N m to within 1e-6, its end state included."""
    import dataclasses

    from scipy.integrate import solve_ivp

    from rabbit_pin.simulate.rigid import MAX_STEP_FACTOR

    sol = periodic[1]
    sim = Simulator(robot, sol, mu=1000.0, torque_limit=1e3)
    sim.stairs = dataclasses.replace(sim.stairs, rise=0.5)
    ts, xs, rep, nxt = sim.step(sol.q[0], sol.dq[0], "left")
    assert rep.ending == "no-touchdown" and nxt is None and not rep.touchdown and not rep.ok
    assert rep.end_time == MAX_STEP_FACTOR * sol.problem.duration == ts[-1]
    np.testing.assert_array_equal(xs[-1], rep.end_state)
    x0 = np.concatenate((sol.q[0], sol.dq[0]))
    fine = solve_ivp(lambda t, x: sim.rhs(t, x, "left"), (0.0, ts[-1]), x0, method="DOP853",
                     rtol=1e-12, atol=1e-12, t_eval=ts)  # fmt: skip
    assert fine.success and np.abs(fine.y.T - xs).max() < 1e-6


def test_a_simulator_refuses_a_nonpositive_or_infinite_bandwidth_friction_or_torque_limit(
    robot, periodic
):
    """omega, mu and torque_limit must each be finite and > 0, however small (0.5 is
    accepted for each), and a refusal names the argument and what was expected."""
    sol = periodic[1]
    sim = Simulator(robot, sol, omega=0.5, mu=0.5, torque_limit=0.5)
    assert (sim.kp, sim.kd, sim.mu, sim.limit) == (0.25, 1.0, 0.5, 0.5)
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(InvalidArgumentError, match=r"^omega=.*; expected a positive bandwidth"):
            Simulator(robot, sol, omega=bad)
    saturation = r"^torque_limit=.*; expected a finite controller saturation"
    for bad in (0.0, -0.5, np.inf, np.nan):
        if bad != np.inf:  # mu = inf is no friction limit
            with pytest.raises(InvalidArgumentError, match=r"^mu=.*; expected a friction coeff"):
                Simulator(robot, sol, mu=bad)
        with pytest.raises(InvalidArgumentError, match=saturation):
            Simulator(robot, sol, torque_limit=bad)
    assert Simulator(robot, sol, mu=np.inf).mu == np.inf


def test_with_no_friction_limit_an_unloading_foot_ends_in_flight(robot, periodic):
    """mu = inf: only F_z > 0 holds the contact. A +3 rad/s push on dq1 unloads the foot
    before touch-down is looked for, a +1 rad/s push after: each step ends as a flight where
    F_z reaches 0 (marked slipped, not clean, no next state), at the instant where a finite
    mu (1000) ends it as a slip, the cone failing as F_z falls to 0."""
    from rabbit_pin.simulate import ARM_FRACTION

    sol = periodic[1]
    arm = ARM_FRACTION * sol.problem.duration
    free, rough = Simulator(robot, sol, mu=np.inf), Simulator(robot, sol, mu=1000.0)
    for rate, half in ((3.0, "arm"), (1.0, "rest")):
        dq0 = sol.dq[0] + np.array([rate, 0.0, 0.0, 0.0, 0.0])
        ts, xs, rep, nxt = free.step(sol.q[0], dq0, "left")
        assert rep.ending == "flight" and rep.slipped and not rep.ok and nxt is None
        assert (rep.end_time < arm) == (half == "arm") and not rep.touchdown
        assert abs(rep.end_grf[1]) < 1e-6 and abs(rep.end_grf[0]) > 10.0  # F_x still pushes
        assert ts[-1] == rep.end_time
        np.testing.assert_array_equal(xs[-1], rep.end_state)
        slip = rough.step(sol.q[0], dq0, "left")[2]
        assert slip.ending == "slip" and slip.end_time == pytest.approx(rep.end_time, abs=1e-3)


def test_an_impulse_under_one_newton_second_or_pulling_is_judged_by_its_sign(robot, periodic, ref):
    """With the next tread raised after planning the swing foot strikes it near the top of
    its swing, moving mostly forward, and the impulse into the tread falls as the tread
    rises (29 N s at the planned 0.2 m). At 0.385 m it is about 0.5 N s, still into the tread
    (the independent model's impulse, 0 < F_z < 1): with mu 1000 the impact is admissible,
    its friction |F_x| / F_z, a touch-down. At 0.39 m the tread would have to pull
    (F_z < 0): no friction ratio (inf), an inadmissible impact."""
    import dataclasses

    sol = periodic[1]
    sim = Simulator(robot, sol, mu=1000.0, torque_limit=1e3)
    for rise, admissible in ((0.385, True), (0.39, False)):
        sim.stairs = dataclasses.replace(sol.problem.stairs, rise=rise)
        rep = sim.step(sol.q[0], sol.dq[0], "left")[2]
        assert rep.touchdown and rep.touchdown_position[1] == pytest.approx(rise, abs=1e-9)
        x = np.array(rep.end_state)
        dq7, (fx, fz) = ref.impact(x[:5], x[5:])
        assert rep.impact_normal == pytest.approx(fz, rel=1e-6, abs=1e-9)
        lift = dq7[1]
        if admissible:
            assert 0.0 < fz < 1.0 and lift > 0.0 and abs(fx) <= 1000.0 * fz
            assert rep.impact_friction == pytest.approx(abs(fx) / fz, rel=1e-6)
            assert rep.valid_impact is True and rep.ending == "touchdown"
        else:
            assert fz < 0.0
            assert rep.impact_friction == float("inf")
            assert rep.valid_impact is False and rep.ending == "bad-impact"


def test_the_least_clearance_counts_until_just_before_touch_down(robot, periodic):
    """On stairs of 0.35 m treads and 0.25 m rises (set after planning) the planned step's
    swing tibia comes closest to the stairs as it lands: 1.6 cm from the nosing of the tread
    beyond, 12 ms before touch-down, and no nearer than 3.8 cm before that. min_clearance is
    the least clearance of the tibia segment (Stairs.segment_clearance, exact) over the
    samples from 0.1 T after lift-off to 0.02 T (10 ms) before touch-down, so it is that
    1.6 cm, and the step is clean."""
    import dataclasses

    sol = periodic[1]
    T = sol.problem.duration
    sim = Simulator(robot, sol)
    sim.stairs = dataclasses.replace(sim.stairs, tread=0.35, rise=0.25)
    ts, xs, rep, _ = sim.step(sol.q[0], sol.dq[0], "left")
    assert rep.ok and rep.touchdown and not rep.scuffed
    pts = robot.points(xs[:, :5], "left")
    clear = sim.stairs.segment_clearance(pts["swing_foot"], pts["swing_knee"])
    window = (ts > 0.1 * T) & (ts < ts[-1] - 0.02 * T)
    assert rep.min_clearance == pytest.approx(clear[window].min(), abs=1e-12)
    assert 0.01 < rep.min_clearance < 0.02
    assert ts[window][clear[window].argmin()] > ts[-1] - 0.1 * T  # it comes as the foot lands


def test_a_landing_off_the_next_tread_is_a_scuff(robot, periodic):
    """On treads widened to 1 m after planning, the planned step lands at 0.4 m, in front of
    the next tread (from 0.5 m to 1.5 m): a scuff, whatever else the step did (here its
    swing tibia also starts inside the widened tread it lifts off beside)."""
    import dataclasses

    sol = periodic[1]
    sim = Simulator(robot, sol, mu=10.0, torque_limit=1e3)
    sim.stairs = dataclasses.replace(sim.stairs, tread=1.0)
    rep = sim.step(sol.q[0], sol.dq[0], "left")[2]
    assert rep.ending == "touchdown" and rep.valid_impact
    assert rep.touchdown_position[0] == pytest.approx(0.4, abs=5e-3)
    assert rep.scuffed is True and "scuff" in rep.flags and not rep.ok


def test_a_level_step_is_clean_only_on_the_next_tread(robot):
    """A level walk's step lands 0.40 m ahead. Level ground has no risers, so only the
    landing check tells the treads apart: it is on the next tread (within half a tread of
    x = w) for treads 0.3 and 0.4 m wide, clean; off it for 0.25 m (0.15 > 0.125 m) and
    0.9 m (0.5 > 0.45 m), a scuff and the step's only flaw."""
    from rabbit_pin.stairs import Stairs

    sol = rp.solve(rp.stair_problem(robot, rise=0.0, tread=0.4), robot, starts=1)
    assert sol.success
    for tread, on in ((0.3, True), (0.4, True), (0.25, False), (0.9, False)):
        sim = Simulator(robot, sol)
        sim.stairs = Stairs(tread, 0.0)
        rep = sim.step(sol.q[0], sol.dq[0], "left")[2]
        assert rep.ending == "touchdown" and rep.valid_impact and not rep.slipped
        assert rep.touchdown_position[0] == pytest.approx(0.4, abs=5e-3)
        assert rep.min_clearance > 0.0 and rep.min_body_clearance >= -1e-9
        assert rep.scuffed is (not on) and rep.ok is on


def test_a_steps_samples_are_evenly_spaced_in_its_two_parts(robot, periodic):
    """As Simulator.step documents: 60 samples up to t_arm and 80 from t_arm to touch-down
    (139, t_arm shared); a contact that fails before t_arm (mu = inf, +3 rad/s on dq1), at
    t_end: int(60 t_end / t_arm) + 1 from 0 to t_end, as finely spaced as the first part."""
    from rabbit_pin.simulate import ARM_FRACTION

    sol = periodic[1]
    t_arm = ARM_FRACTION * sol.problem.duration
    ts, _, rep, _ = Simulator(robot, sol).step(sol.q[0], sol.dq[0], "left")
    assert rep.ending == "touchdown" and len(ts) == 139
    np.testing.assert_allclose(ts[:60], np.linspace(0.0, t_arm, 60), rtol=0, atol=1e-15)
    np.testing.assert_allclose(ts[59:], np.linspace(t_arm, rep.end_time, 80), rtol=0, atol=1e-15)
    dq0 = sol.dq[0] + np.array([3.0, 0.0, 0.0, 0.0, 0.0])
    ts, _, rep, _ = Simulator(robot, sol, mu=np.inf).step(sol.q[0], dq0, "left")
    assert rep.end_time < t_arm and len(ts) == int(60 * rep.end_time / t_arm) + 1
    np.testing.assert_allclose(ts, np.linspace(0.0, rep.end_time, len(ts)), rtol=0, atol=1e-15)
    assert np.diff(ts).max() <= t_arm / 59


def test_the_swing_height_is_that_of_the_stance_given(lopsided, periodic):
    """Simulator.swing_height: the swing foot's height above the next tread in the stance
    given, for a robot whose right tibia is 5 cm longer (the two stances differ)."""
    sol = periodic[1].for_robot(lopsided)  # RABBIT's states, given to the lopsided robot
    sim = Simulator(lopsided, sol)
    x = np.concatenate((sol.q[10], sol.dq[10]))
    h = {}
    for stance in ("left", "right"):
        h[stance] = sim.swing_height(x, stance)
        foot = lopsided.points(sol.q[10], stance)["swing_foot"]
        assert h[stance] == pytest.approx(foot[1] - sol.problem.stairs.rise, abs=1e-15)
    assert abs(h["left"] - h["right"]) > 0.01
