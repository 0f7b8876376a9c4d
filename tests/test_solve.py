"""Full solves (``rabbit_pin.solver.driver``, slow): the paper's climb, descent, level walking, the
calibration multi-start, periodic and exact periodic climbs, Bolt and the five-link walker;
every limit checked on the dense grid and through independent models."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from five_link_urdf import HZD_WALKER
from helpers import (
    _foot_contact,
    _ground_torque_row,
    _pin_state,
)
from reference_model import ReferenceBiped, reference_biped

import rabbit_pin as rp
from rabbit_pin.cli import main
from rabbit_pin.problem import TABLE2_END, TABLE2_START


@pytest.mark.slow
@pytest.mark.xdist_group("default_climb")
def test_default_climb_is_a_feasible_optimum(default_climb):
    code, sol, out = default_climb
    assert code == 0 and sol.success, sol.message
    m = sol.metrics
    assert m["max_abs_u_all"] <= 150.0
    assert m["max_abs_dq"] <= 10.0 + 1e-6
    assert m["max_friction"] <= 0.69 + 1e-6
    assert m["min_fz"] >= 10.0 - 1e-6
    assert m["min_clearance"] >= 0.02 - 1e-6 and m["min_clearance_slack"] >= -1e-6
    assert m["max_abs_tau_v"] <= 1.0 + 1e-6
    assert np.abs(sol.q[0] - TABLE2_START).max() <= 1e-9
    assert np.abs(sol.q[-1] - TABLE2_END).max() <= 1e-9
    assert len(sol.t) == 401  # 10x the optimizer's 41 samples
    for name in ("torques", "friction", "angles", "stick"):
        assert (out / f"{name}.png").stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.parametrize("command, rise", [("descend", -0.2), ("walk", 0.0)])
def test_descent_and_level_walking_are_feasible(command, rise, tmp_path):
    assert main([command, "--output", str(tmp_path), "-q", "--no-figures"]) == 0
    sol = rp.Solution.load(tmp_path)
    m, lim = sol.metrics, sol.problem.limits
    assert sol.success and sol.problem.stairs.rise == rise
    assert m["max_violation"] <= 1e-6
    assert m["max_abs_u_all"] <= lim.torque and m["max_abs_dq"] <= lim.speed + 1e-6
    assert m["max_friction"] <= lim.mu + 1e-6 and m["min_fz"] >= lim.normal_force - 1e-6
    assert m["min_clearance"] >= lim.clearance - 1e-6
    ref = reference_biped()
    tau, grf = ref.inverse_dynamics_batch(sol.q, sol.dq, sol.ddq)
    assert m["max_abs_tau_v"] == pytest.approx(np.abs(tau[:, 0]).max(), rel=1e-6, abs=1e-7)
    assert m["max_friction"] == pytest.approx(np.max(np.abs(grf[:, 0]) / grf[:, 1]), rel=1e-7)


def test_slsqp_reaches_a_feasible_optimum_of_the_climb(paper):
    """The SQP route (the paper's family of methods) on the same problem and dense checks
    (``paper``: ``rp.solve(rp.ClimbProblem(), robot, solver="SLSQP")``, solved once for the
    session and used by fast tests too, so this one is no longer marked slow)."""
    sol = paper
    assert sol.success, sol.message
    assert sol.metrics["max_violation"] <= 1e-6
    assert sol.solver["method"] == "SLSQP"
    assert 300.0 < sol.cost < 600.0  # the trust-constr optimum is J = 496


@pytest.mark.slow
@pytest.mark.parametrize("dense_factor", [1, 10])
def test_calibration_optimum_is_reached_by_multistart(dense_factor, tmp_path):
    """Issue 3's calibration: degree 4, Table 2 ends, 2 cm clearance from the first sample after
    lift-off; an independent implementation found J ~= 2.18e3 N^2 m^2 s with limits at the 41
    samples. Multi-start must do at least as well there, and on the 10x grid stay feasible."""
    args = ["climb", "--clearance-ramp", "0.025", "--starts", "10", "--dense-factor"]
    assert main([*args, str(dense_factor), "--output", str(tmp_path), "-q", "--no-figures"]) == 0
    sol = rp.Solution.load(tmp_path)
    m = sol.metrics
    assert sol.success and m["max_violation"] <= 1e-6
    assert len(sol.t) == 40 * dense_factor + 1
    assert m["max_abs_dq"] <= 10.0 + 1e-6 and m["max_friction"] <= 0.69 + 1e-6
    assert m["min_fz"] >= 10.0 - 1e-6 and m["max_abs_tau_v"] <= 1.0 + 1e-6
    assert m["min_clearance"] >= 0.02 - 1e-6 and m["min_clearance_slack"] >= -1e-6
    if dense_factor == 1:
        assert sol.cost <= 2.185e3
    else:  # the dense grid costs a little more, but far less than the single start's 3.95e3
        assert sol.cost <= 2.4e3
    ref = reference_biped()
    tau, grf = ref.inverse_dynamics_batch(sol.q, sol.dq, sol.ddq)
    assert m["max_abs_tau_v"] == pytest.approx(np.abs(tau[:, 0]).max(), rel=1e-6, abs=1e-7)
    assert m["max_friction"] == pytest.approx(np.max(np.abs(grf[:, 0]) / grf[:, 1]), rel=1e-7)


@pytest.mark.slow
def test_periodic_climb_of_the_paper_stairs(robot, tmp_path):
    """Degree 6, hip 40 % of the tread behind the stance foot at lift-off (Table 2's ends
    admit no periodic step within the limits at degree 4-6): every limit of the climb, and the
    step repeats through its own impact, recomputed from solution.json."""
    p = rp.stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4, degree=6, periodic=True)
    sol = rp.solve(p, robot, solver="SLSQP")
    assert sol.success, sol.message
    sol.save(tmp_path)
    back = rp.Solution.load(tmp_path)
    imp = robot.impact(back.q[-1], back.dq[-1], back.problem.stance)
    assert np.abs(back.dq[0] - imp.dq).max() <= 1e-6
    assert imp.impulse[1] > 0 and abs(imp.impulse[0]) <= 0.69 * imp.impulse[1] + 1e-9
    assert imp.liftoff_velocity[1] > 0
    assert np.abs(robot.relabel(back.q[-1]) - back.q[0]).max() <= 1e-3
    m = back.metrics
    assert m["max_abs_u_all"] <= 150 + 1e-6 and m["max_abs_dq"] <= 10 + 1e-6
    assert m["max_friction"] <= 0.69 + 1e-6 and m["max_abs_tau_v"] <= 1 + 1e-6
    assert m["min_clearance_slack"] >= -1e-6


@pytest.mark.slow
@pytest.mark.xdist_group("exact")
def test_exact_periodic_climb(robot, exact, tmp_path):
    """Periodic, tau_v = 0 along the step: every limit of the climb on the dense grid, tau_v
    through the independent sympy model, periodicity through the impact map from the file."""
    p, sol = exact
    assert sol.success, sol.message
    sol.save(tmp_path)
    back = rp.Solution.load(tmp_path)
    assert back.basis.startswith("bernstein in s = (theta")
    m = back.metrics
    assert m["max_abs_tau_v"] <= 1e-6
    ref = reference_biped()
    tv = ref.inverse_dynamics_batch(back.q, back.dq, back.ddq)[0][:, 0]
    assert np.abs(tv).max() <= 1e-6
    imp = robot.impact(back.q[-1], back.dq[-1], "left")
    assert np.abs(back.dq[0] - imp.dq).max() <= 1e-6
    assert imp.impulse[1] > 0 and abs(imp.impulse[0]) <= 0.69 * imp.impulse[1] + 1e-9
    assert imp.liftoff_velocity[1] > 0
    assert back.t[-1] == pytest.approx(0.5, abs=1e-6)
    assert m["max_abs_u_all"] <= 150 + 1e-6 and m["max_abs_dq"] <= 10 + 1e-6
    assert m["max_friction"] <= 0.69 + 1e-6 and m["min_fz"] >= 10 - 1e-6
    assert m["min_clearance_slack"] >= -1e-6
    assert np.abs(back.q[0] - p.q_start).max() <= 1e-9
    assert np.abs(back.q[-1] - p.q_end).max() <= 1e-9


def _check_solution(robot: rp.Biped, out: Path):
    """Replay the saved u and tau_v through Pinocchio's constrained forward dynamics (not the
    optimizer's inverse dynamics): the saved accelerations and a pressed foot come back; the
    saved torques, tau_v and clearance keep their limits."""
    d = json.loads((out / "solution.json").read_text())
    assert d["success"], d["message"]
    q, dq, ddq, u, tau_v = (np.array(d[k]) for k in ("q", "dq", "ddq", "u", "tau_v"))
    stance = d["problem"]["stance"]
    m = robot.stance_map(stance)
    model, data = robot.model, robot.model.createData()
    lim = d["problem"]["limits"]
    torque_row = _ground_torque_row(robot, stance)
    for i in range(0, len(q), 10):
        x, v, a = _pin_state(robot, q[i], dq[i], ddq[i], stance)
        tau_theta = np.linalg.solve(m.A.T, np.concatenate(([tau_v[i]], u[i])))
        ground = tau_v[i] * torque_row
        tau_pin = np.concatenate((np.zeros(3), tau_theta[1:] - ground[3:])) + ground
        J, drift = _foot_contact(robot, x, v, stance)
        acc = pin.forwardDynamics(model, data, x, v, tau_pin, J, drift)
        np.testing.assert_allclose(acc, a, rtol=0, atol=1e-8 * max(1.0, np.abs(a).max()))
        assert data.lambda_c[1] >= lim["normal_force"] - 1e-6
        assert abs(data.lambda_c[0]) <= lim["mu"] * data.lambda_c[1] + 1e-6
    assert np.abs(u).max() <= lim["torque"] + 1e-6
    assert np.abs(tau_v).max() <= lim["tau_v"] + 1e-6
    assert d["metrics"]["min_clearance"] >= lim["clearance"] - 1e-6
    return d


@pytest.mark.slow
def test_bolt_climb_cli(tmp_path, bolt):
    out = tmp_path / "bolt"
    code = main(
        [
            "climb", "--robot", "bolt", "--rise", "0.05", "--tread", "0.10",
            "--knee-bend", "0.1", "--output", str(out), "--no-figures", "--quiet",
        ]
    )  # fmt: skip
    assert code == 0
    d = _check_solution(bolt, out)
    assert d["robot"] == "bolt" and d["problem"]["stairs"] == {"tread": 0.1, "rise": 0.05}
    assert np.all(np.array(d["q"])[:, [1, 4]] <= 1e-9)  # knees bent backward throughout


@pytest.mark.slow
def test_five_link_walker_climb(tmp_path, walker_urdf):  # 59 iterations, 32 s on 2 shared cores
    out = tmp_path / "walker"
    code = main(
        [
            "climb", "--robot", str(walker_urdf), "--rise", "0.1", "--tread", "0.4",
            "--knee-bend", "0.1", "--output", str(out), "--no-figures", "--quiet",
        ]
    )  # fmt: skip
    assert code == 0
    robot = rp.load_biped(walker_urdf)
    d = _check_solution(robot, out)
    # the saved motion through the independent model: tau_v within its bound, same u
    ref = ReferenceBiped(HZD_WALKER)
    q, dq, ddq, u = (np.array(d[k]) for k in ("q", "dq", "ddq", "u"))
    tau_ref, _ = ref.inverse_dynamics_batch(q, dq, ddq)
    np.testing.assert_allclose(tau_ref[:, 1:], u, atol=1e-6 * np.abs(u).max())
    assert np.abs(tau_ref[:, 0]).max() <= d["problem"]["limits"]["tau_v"] * (1 + 1e-3)
