"""Issue #15's robust gait: an exact periodic gait with a push margin (climb --push-margin)
that climbs 10 stairs in both engines from pushes of -0.3 and +0.3 rad/s on the stance tibia's
rate, with no slip, no flight, no scuff; the nominal exact gait does not (slow: one ~30 s
solve, then 10-stair runs; docs/beyond-the-paper.md)."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.cli import main

#: the command of docs/beyond-the-paper.md (and benchmarks/robust_gait.py)
ROBUST = ["climb", "--exact", "--hip-back", "0.4", "--torso-lean", "0.10", "--degree", "8"]
ROBUST += ["--duration", "0.55", "--mu", "0.55", "--normal-force", "30", "--push-margin", "0.3"]
ROBUST += ["--solver", "SLSQP"]
#: the ground and the motors: the paper's friction, RABBIT's torque limit
MU, TORQUE = 0.69, 150.0


#: one worker builds this module's solve under pytest -n 2 --dist loadgroup
pytestmark = pytest.mark.xdist_group("robust")


@pytest.fixture(scope="module")
def robust(tmp_path_factory):
    out = tmp_path_factory.mktemp("robust")
    assert main([*ROBUST, "--output", str(out), "-q", "--no-figures"]) == 0
    sol = rp.Solution.load(out)
    assert sol.success and sol.problem.push == 0.3 and sol.problem.limits.mu == 0.55
    return sol


def _push(p: float) -> np.ndarray:
    return np.array([p, 0.0, 0.0, 0.0, 0.0])


@pytest.mark.slow
@pytest.mark.parametrize("push", [-0.3, 0.3])
def test_the_robust_gait_survives_the_push_in_the_rigid_simulator(robot, robust, push):
    reports, _, _ = rp.Simulator(robot, robust, torque_limit=TORQUE, mu=MU).run(10, _push(push))
    assert len(reports) == 10, [(r.step, r.ending, r.end_time) for r in reports]
    for r in reports:
        assert r.ok and r.ending == "touchdown" and not r.scuffed and r.valid_impact
        assert r.max_friction <= MU and r.min_fz > 0.0 and r.max_torque <= TORQUE + 1e-9
    T = robust.problem.duration
    first, last = reports[0].touchdown_time, reports[-1].touchdown_time
    assert (first < T - 0.1) if push > 0 else (first > T + 0.3)  # the push took effect ...
    assert abs(last - T) < 0.01  # ... and the gait came back


@pytest.mark.slow
@pytest.mark.parametrize("push", [-0.3, 0.3])
def test_the_robust_gait_survives_the_push_in_mujoco(robot, robust, push):
    pytest.importorskip("mujoco")
    from rabbit_pin.mujoco import simulate_mujoco

    reports, _, extra = simulate_mujoco(robot, robust, 10, push, torque_limit=TORQUE, mu=MU)
    assert extra["clean"] and extra["climbed"] == 10, [(r.step, r.ending) for r in reports]
    assert all(r.ending == "touchdown" and r.scuffs == 0 and r.ok for r in reports)
    T = robust.problem.duration
    assert (reports[0].duration < T - 0.1) if push > 0 else (reports[0].duration > T + 0.3)


@pytest.mark.slow
@pytest.mark.xdist_group("exact")
def test_the_nominal_exact_gait_slips_under_the_same_push(robot, exact):
    """The contrast: without the push margin the +0.3 push makes the stance foot slip."""
    _, sol = exact
    reports, _, _ = rp.Simulator(robot, sol, torque_limit=TORQUE, mu=MU).run(10, _push(0.3))
    assert len(reports) == 1 and reports[0].ending == "slip"
