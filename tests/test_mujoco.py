"""MuJoCo as a second engine: the generated model agrees with Pinocchio, and a gait climbs."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import rabbit_pin as rp
from rabbit_pin.cli import main

mujoco = pytest.importorskip("mujoco")
from rabbit_pin.mujoco import MujocoBiped, mjcf, simulate_mujoco, step_table  # noqa: E402
from rabbit_pin.simulate import write_simulation  # noqa: E402


def _robots():
    out = [("rabbit", rp.load_rabbit())]
    try:
        out.append(("bolt", rp.load_biped("bolt")))
    except rp.RabbitPinError:  # example-robot-data missing
        pass
    return out


ROBOTS = _robots()


@pytest.mark.parametrize("name,robot", ROBOTS, ids=[n for n, _ in ROBOTS])
def test_mujoco_mass_matrix_and_bias_equal_pinocchios_in_floating_coordinates(name, robot):
    mb = MujocoBiped(robot, rp.Stairs(), 2)
    model, data = robot.model, robot.model.createData()
    assert mb.m.nv == model.nv and mb.m.nu == model.nv - 3
    rng = np.random.default_rng(7)
    for _ in range(5):
        q, v = rng.uniform(-1.5, 1.5, model.nq), rng.uniform(-3.0, 3.0, model.nv)
        mb.set_state(q, v)
        mb.forward()
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        assert np.abs(mb.mass_matrix() - M).max() <= 1e-9 * max(1.0, np.abs(M).max())
        h = pin.rnea(model, data, q, v, np.zeros(model.nv))
        assert np.abs(mb.bias() - h).max() <= 1e-9 * max(1.0, np.abs(h).max())


@pytest.mark.parametrize("name,robot", ROBOTS, ids=[n for n, _ in ROBOTS])
def test_mujoco_pinned_dynamics_in_paper_coordinates(name, robot):
    """Projected through J_phi (base/paper Jacobian from MuJoCo's foot Jacobian) with the
    stance foot pinned, MuJoCo's M and bias are the package's mass_matrix and
    inverse_dynamics(q, dq, 0): this checks mj_jac and mj_jacDot too."""
    from rabbit_pin.model.dynamics import mass_matrix

    mb = MujocoBiped(robot, rp.Stairs(), 2)
    rng = np.random.default_rng(11)
    for stance in ("left", "right"):
        sm = robot.stance_map(stance)
        for _ in range(4):
            q, dq = rng.uniform(-0.8, 0.8, 5), rng.uniform(-3.0, 3.0, 5)
            mb.set_state(robot.configuration(q, stance), robot.velocity(q, dq, stance))
            mb.forward()
            J, jdv = mb.foot_jacobian(stance)
            assert np.abs(J[:, :2] - np.eye(2)).max() <= 1e-12
            assert np.abs(J @ mb.state()[1]).max() <= 1e-12  # the foot is at rest
            jphi = np.vstack((-J[:, 2:] @ sm.A, sm.A))
            a = np.concatenate((-jdv, np.zeros(robot.model.nv - 2)))  # foot acceleration 0
            M = jphi.T @ mb.mass_matrix() @ jphi
            H = jphi.T @ (mb.mass_matrix() @ a + mb.bias())
            M_ref = mass_matrix(robot, q[None], stance)[0]
            H_ref = robot.inverse_dynamics(q, dq, np.zeros(5), stance).tau
            assert np.abs(M - M_ref).max() <= 1e-9 * np.abs(M_ref).max()
            assert np.abs(H - H_ref).max() <= 1e-9 * max(1.0, np.abs(H_ref).max())


def test_mjcf_feet_and_stairs(robot=ROBOTS[0][1]):
    st = rp.Stairs(tread=0.4, rise=0.2)
    mb = MujocoBiped(robot, st, 3, mu=0.5)
    names = [mujoco.mj_id2name(mb.m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(mb.m.ngeom)]
    assert {"left_foot", "right_foot", "tread_-1", "tread_4"} <= set(names)
    assert mb.m.opt.timestep == pytest.approx(2e-4)
    assert mb.m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    g = names.index("left_foot")
    assert mb.m.geom_size[g, 0] == pytest.approx(0.005) and mb.m.geom_friction[g, 0] == 0.5
    # the foot centre at the frame of the Pinocchio model
    q = np.array([0.1, 0.3, -0.2, 0.4, 0.5])
    mb.set_state(robot.configuration(q, "left", (0.4, 0.2)), np.zeros(robot.model.nv))
    mb.forward()
    assert mb.foot("left") == pytest.approx([0.4, 0.2], abs=1e-12)
    assert mb.foot("right") == pytest.approx(
        robot.points(q, "left")["swing_foot"] + [0.4, 0.2], abs=1e-12
    )
    assert "<mujoco" in mjcf(robot, None)  # level floor, no stairs
    with pytest.raises(rp.InvalidArgumentError):
        simulate_mujoco(robot, None, stairs=0)


@pytest.fixture(scope="module")
def periodic(tmp_path_factory):
    """The quickest feasible gait: periodic, time polynomials (about 3 s)."""
    out = tmp_path_factory.mktemp("periodic")
    args = ["climb", "--periodic", "--hip-back", "0.4", "--degree", "6", "--solver", "SLSQP"]
    assert main([*args, "--output", str(out), "-q", "--no-figures"]) == 0
    return out, rp.Solution.load(out)


@pytest.mark.slow
def test_mujoco_climbs_a_solved_gait_and_writes_a_replayable_simulation(periodic, tmp_path):
    sol_dir, sol = periodic
    robot = rp.load_rabbit()
    reports, samples, extra = simulate_mujoco(robot, sol, stairs=3)
    table = step_table(reports)
    assert len(table.splitlines()) == 4
    assert [r.ending for r in reports] == ["touchdown"] * 3 and extra["clean"]
    for k, r in enumerate(reports):
        assert r.ok and r.landing_geom == f"tread_{k + 1}"
        assert abs(r.duration - 0.5) < 0.01
        assert np.abs(r.landing_offset).max() < 0.01  # within 1 cm of the tread's middle
        assert r.max_friction < sol.problem.limits.mu and r.min_fz > 0.0
        assert r.stance_slide < 5e-3 and r.max_torque <= 150.0 + 1e-9
    path = write_simulation(
        tmp_path, robot.model.name, reports, samples, {**extra, "solution": str(sol_dir)}
    )
    data = json.loads(path.read_text())
    assert data["format"] == "rabbit_pin.simulation/1" and data["engine"] == "mujoco"
    assert len(data["samples"]) == 3 and all(s["ok"] for s in data["steps"])
    html = tmp_path / "sim.html"
    assert main(["view", str(tmp_path), "--simulation", "--html", str(html)]) == 0
    assert len(html.read_text()) > 100_000


@pytest.mark.slow
def test_simulate_cli_engine_mujoco(periodic, tmp_path, capsys, monkeypatch):
    sol_dir, _ = periodic
    out = tmp_path / "mj"
    args = ["simulate", str(sol_dir), "--engine", "mujoco", "--stairs", "1", "-o", str(out)]
    assert main(args) == 0
    assert "climbed 1 stairs in MuJoCo" in capsys.readouterr().out
    data = json.loads((out / "simulation.json").read_text())
    assert data["engine"] == "mujoco" and data["steps"][0]["ending"] == "touchdown"
    # without MuJoCo: one line naming the extra, exit 1
    import rabbit_pin.mujoco.model as model

    monkeypatch.setattr(model, "mujoco", None)
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'rabbit-pin[mujoco]'" in err[0]


@pytest.mark.slow
def test_mujoco_push_that_unloads_the_foot_stops_the_run(periodic):
    """The +1 rad/s push that the rigid simulator ends as a slip: in MuJoCo the stance foot
    loses its contact (or slides) in the first step, and the run stops there."""
    _, sol = periodic
    reports, samples, extra = simulate_mujoco(rp.load_rabbit(), sol, stairs=3, push=1.0)
    assert len(reports) == len(samples) == 1 and not extra["clean"]
    r = reports[0]
    assert r.ending in ("flight", "slip") and not r.ok and not r.touchdown
    assert 0.2 < r.end_time < 0.5


@pytest.mark.slow
def test_mujoco_tracks_the_exact_gaits_virtual_constraints(tmp_path):
    """The phase-based controller (h(theta)) in MuJoCo: the exact periodic gait (a ~50 s
    solve) climbs 3 stairs at its planned 0.5 s steps and needs the friction it planned."""
    args = ["climb", "--exact", "--hip-back", "0.4", "--degree", "6", "--solver", "SLSQP"]
    assert main([*args, "--output", str(tmp_path), "-q", "--no-figures"]) in (0, 2)
    sol = rp.Solution.load(tmp_path)
    assert sol.success and sol.problem.zero_dynamics == "exact"
    reports, _, extra = simulate_mujoco(rp.load_rabbit(), sol, stairs=3)
    assert extra["clean"] and [r.ending for r in reports] == ["touchdown"] * 3
    for r in reports:
        assert abs(r.duration - 0.5) < 5e-3 and r.max_friction < 0.3 and r.min_fz > 80.0
        assert np.abs(r.landing_offset).max() < 5e-3 and r.stance_slide < 2e-3
