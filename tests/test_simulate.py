"""Closed-loop hybrid simulation: energy, touch-down events, the paper's step in closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from reference_model import reference_biped
from scipy.integrate import solve_ivp

import rabbit_pin as rp
from rabbit_pin import solve
from rabbit_pin.cli import main
from rabbit_pin.problem import ClimbProblem
from rabbit_pin.simulate import ARM_FRACTION, Simulator


@pytest.fixture(scope="module")
def robot():
    return rp.load_rabbit()


@pytest.fixture(scope="module")
def paper(robot):
    return solve(ClimbProblem(), robot, solver="SLSQP")


def test_zero_torque_single_support_conserves_energy(robot, paper):
    """No torque, no impact: KE + PE of the independent sympy model stays constant."""
    sim = Simulator(robot, paper)
    sim.control_on = False
    ref = reference_biped()
    x0 = np.concatenate((paper.q[0], paper.dq[0]))
    out = solve_ivp(
        lambda t, x: sim.rhs(t, x, "left"), (0.0, 0.15), x0, method="DOP853",
        rtol=1e-10, atol=1e-10, dense_output=True,
    )  # fmt: skip
    energies = [sum(ref.energy(x[:5], x[5:])) for x in out.y.T]
    assert out.success
    assert np.ptp(energies) <= 1e-6 * max(abs(energies[0]), 1.0)
    assert np.abs(out.y[:, -1] - x0).max() > 1e-2  # it did move


def test_the_touchdown_event_is_the_first_crossing(robot, paper):
    """The planned step must touch down near T on the next tread; the located event is where
    the foot reaches the tread height, and the foot is above it everywhere before."""
    sim = Simulator(robot, paper)
    ts, xs, rep, nxt = sim.step(paper.q[0], paper.dq[0], "left")
    assert rep.touchdown and nxt is not None
    assert rep.touchdown_time == pytest.approx(paper.problem.duration, abs=2e-3)
    assert sim.swing_height(xs[-1], "left") == pytest.approx(0.0, abs=1e-9)
    # a fine look between arming and the event: no earlier crossing was stepped over
    armed = ts >= ARM_FRACTION * paper.problem.duration
    h = [sim.swing_height(x, "left") for x in xs[armed][:-1]]
    assert max(h) > 0.0  # the foot rose above the tread ...
    assert not [i for i in range(len(h) - 1) if h[i] > 0.0 >= h[i + 1]]  # ... came down once
    assert rep.max_tracking_error <= 1e-6  # it starts on its own reference
    assert rep.touchdown_position == pytest.approx([0.4, 0.2], abs=2e-3)


def test_simulate_cli_flags_the_paper_steps_impact(paper, tmp_path, capsys):
    """The paper-formulation step hits the next tread with an impulse outside the friction
    cone (its step does not repeat): the climb is reported as not clean, exit code 2."""
    paper.save(tmp_path)
    code = main(["simulate", str(tmp_path), "--stairs", "1", "--no-poincare"])
    out = capsys.readouterr()
    assert code == 2 and "bad-impact" in out.out
    assert (tmp_path / "simulation.json").exists()
    assert main(["simulate", str(tmp_path / "missing")]) == 1


def test_view_replays_a_simulation_offline(paper, tmp_path):
    paper.save(tmp_path)
    assert main(["simulate", str(tmp_path), "--stairs", "2", "--no-poincare"]) in (0, 2)
    html = tmp_path / "sim.html"
    assert main(["view", str(tmp_path), "--simulation", "--html", str(html)]) == 0
    text = html.read_text()
    assert text.lstrip().startswith("<!DOCTYPE html>") and len(text) > 100_000


def test_simulate_and_view_reject_bad_requests(paper, tmp_path, capsys):
    paper.save(tmp_path)
    assert main(["simulate", str(tmp_path), "--stairs", "0"]) == 1
    assert main(["view", str(tmp_path / "nowhere"), "--simulation"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2
    assert "--stairs 0" in err[0] and "simulation.json" in err[1]
