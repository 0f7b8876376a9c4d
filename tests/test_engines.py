"""The engines' configuration and reported quantities, in the fast suite (issue #30): the
MuJoCo model built with the friction asked for (every contact offers it, the header and
simulation.json say it), the MuJoCo step monitor's friction needed, impact friction and
minimum F_z recomputed from the forces fed to it (of either sign), and the rigid simulator's
friction needed on the descent, whose ground force pulls backward (F_x < 0) all step long.
Nothing here runs a long simulation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.cli import main

GOLDEN = Path(__file__).resolve().parent / "golden"


@pytest.fixture(scope="module")
def descent() -> rp.Solution:
    """The README's descent (tests/golden/descend.json): F_x < 0 at every sample."""
    sol = rp.Solution.load(GOLDEN / "descend.json")
    assert sol.grf[:, 0].max() < 0.0
    return sol


# ---------------------------------------------------------------------- MuJoCo's configuration
def _contact_frictions(mb, robot, sol) -> np.ndarray:
    """The sliding friction of every contact MuJoCo makes with both feet on their treads
    (the solution's end posture: the swing foot lands as the stance foot stands)."""
    import mujoco

    q = sol.q[-1]
    mb.set_state(robot.configuration(q, sol.problem.stance), np.zeros(robot.model.nv))
    mujoco.mj_forward(mb.m, mb.d)
    return np.array([mb.d.contact[i].friction[0] for i in range(mb.d.ncon)])


@pytest.mark.parametrize("mu", [0.15, 1.3])
def test_the_mujoco_ground_offers_the_friction_asked_for(robot, descent, mu):
    """With ``mu`` given, every contact the feet make offers mu (MuJoCo combines the two
    geoms' friction by their maximum, so feet, treads and floor must all carry it)."""
    pytest.importorskip("mujoco")
    from rabbit_pin.mujoco import MujocoSimulator

    sim = MujocoSimulator(robot, descent, stairs=2, mu=mu)
    frictions = _contact_frictions(sim.mj, robot, descent)
    assert len(frictions) >= 1, "the feet should touch their treads"
    np.testing.assert_array_equal(frictions, mu)
    collide = (sim.mj.m.geom_contype != 0) | (sim.mj.m.geom_conaffinity != 0)
    np.testing.assert_array_equal(sim.mj.m.geom_friction[collide, 0], mu)
    # and without it, the solution's limit
    default = MujocoSimulator(robot, descent, stairs=2)
    assert default.mu == descent.problem.limits.mu
    np.testing.assert_array_equal(
        _contact_frictions(default.mj, robot, descent), descent.problem.limits.mu
    )


def test_simulate_mujoco_reports_and_builds_the_friction_of_its_mu(
    robot, descent, tmp_path, capsys, monkeypatch
):
    """``rabbit-pin simulate DIR --engine mujoco --mu 0.15``: the header, simulation.json and
    the model the run would step all have 0.15 (the run itself is replaced by a stand-in that
    records the model it was given)."""
    pytest.importorskip("mujoco")
    from rabbit_pin.mujoco import run as mujoco_run

    seen = {}

    def stand_in(self, dq_push=None):
        seen["frictions"] = _contact_frictions(self.mj, self.robot, self.sol)
        collide = (self.mj.m.geom_contype != 0) | (self.mj.m.geom_conaffinity != 0)
        seen["geoms"] = self.mj.m.geom_friction[collide, 0].copy()
        extra = {"engine": "mujoco", "contact": {**self.mj.contact, "mu": self.mu}}
        return [], [], {**extra, "climbed": 0, "clean": True}

    monkeypatch.setattr(mujoco_run.MujocoSimulator, "run", stand_in)
    sol_dir = tmp_path / "descent"
    descent.save(sol_dir)
    out = tmp_path / "mj"
    argv = ["simulate", str(sol_dir), "--engine", "mujoco", "--mu", "0.15", "--stairs", "1"]
    assert main([*argv, "-o", str(out)]) == 0
    header = capsys.readouterr().out.splitlines()[0]
    assert header.endswith("friction 0.15"), header
    np.testing.assert_array_equal(seen["frictions"], 0.15)
    np.testing.assert_array_equal(seen["geoms"], 0.15)
    data = json.loads((out / "simulation.json").read_text())
    assert data["contact"]["mu"] == 0.15


# ---------------------------------------------------------------------- MuJoCo's step monitor
def _monitored(fx_sign: float):
    """A step fed to :class:`StepMonitor` physics step by physics step: a 10 ms impact, then a
    varying stance force whose F_x has the given sign, and the swing foot free. Returns the
    report and the forces fed (after the impact window)."""
    from rabbit_pin.mujoco import FORCE_WINDOW, IMPACT_WINDOW, MujocoStepReport, StepMonitor

    dt, T = 2e-4, 0.5
    mon = StepMonitor(MujocoStepReport(step=0, stance="left"), np.zeros(2), dt, 0.005, T)
    q, tau = np.zeros(5), np.zeros(4)
    n = 2000
    t = dt * np.arange(n)
    fz = 300.0 + 150.0 * np.sin(2 * np.pi * t / 0.13)
    fx = fx_sign * (40.0 + 60.0 * np.sin(2 * np.pi * t / 0.07) ** 2)
    impact = t < IMPACT_WINDOW - 0.5 * dt
    fz[impact], fx[impact] = 2000.0, fx_sign * 900.0
    for k in range(n):
        mon.control(0.0, q, 0.0, tau, tau, 150.0)
        mon.stance_contact(q, np.zeros(2), np.array([fx[k], fz[k]]), True)
        mon.swing_contact(0, [])
        mon.advance()
    rep, _ = mon.finish(mon.t, (np.zeros(7), np.zeros(7)), q, np.zeros(2), np.zeros(2))
    return rep, fx, fz, impact, FORCE_WINDOW, dt


@pytest.mark.parametrize("fx_sign", [1.0, -1.0])
def test_the_mujoco_monitor_reports_the_friction_needed_whatever_its_sign(fx_sign):
    """The friction needed is max |F_x| / F_z of the forces averaged over FORCE_WINDOW steps
    after the impact window, the impact's friction |sum F_x| / sum F_z over it, and both are
    the same for a force pulling backward (a descent) as forward; min F_z is the averaged
    least."""
    rep, fx, fz, impact, window, dt = _monitored(fx_sign)
    after = ~impact
    kernel = np.ones(window) / window
    fxa = np.convolve(fx[after], kernel, mode="valid")
    fza = np.convolve(fz[after], kernel, mode="valid")
    assert rep.max_friction == pytest.approx(np.max(np.abs(fxa) / fza), rel=1e-9)
    assert rep.max_friction > 0.1
    assert rep.min_fz == pytest.approx(fza.min(), rel=1e-9)
    imp = np.array([fx[impact].sum(), fz[impact].sum()]) * dt
    assert rep.impact_friction == pytest.approx(abs(imp[0]) / imp[1], rel=1e-9)
    mirrored, *_ = _monitored(-fx_sign)
    assert mirrored.max_friction == pytest.approx(rep.max_friction, rel=1e-12)
    assert mirrored.impact_friction == pytest.approx(rep.impact_friction, rel=1e-12)


# ---------------------------------------------------------------------- the rigid simulator
def test_the_rigid_simulator_reports_the_descents_friction_needed(robot, descent):
    """One closed-loop step of the descent in the rigid model: its friction needed is near
    the plan's (0.69, on the cone's edge, F_x < 0 throughout; the simulator measures at its
    integration samples, not at the plan's peak), not 0 or a negative number, and its least
    F_z near the plan's."""
    sim = rp.Simulator(robot, descent, mu=np.inf)  # no friction limit: the step runs on
    _, _, rep, _ = sim.step(descent.q[0], descent.dq[0], descent.problem.stance)
    assert rep.touchdown
    assert rep.max_friction == pytest.approx(descent.metrics["max_friction"], rel=0.1)
    assert rep.min_fz == pytest.approx(descent.metrics["min_fz"], rel=0.1)
