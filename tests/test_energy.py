"""Energy (issue #28, ``rabbit_pin.energy``, ``rabbit_pin.model.motors``): the work, electrical
energy and cost of transport of a step against hand integrations, the motor model's spec
table, the energy costs' gradients against finite differences, the torque-vs-work optimality
order, the refusal of the electrical cost without motor data, and the atlas's COT column."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from helpers import fd

import rabbit_pin as rp
from rabbit_pin.cli import EXIT_BAD_INPUT, main
from rabbit_pin.energy import (
    COST_LABELS,
    ENERGY_NODES,
    energy_metrics,
    energy_rows,
    units,
)
from rabbit_pin.errors import InvalidArgumentError, RobotSpecError
from rabbit_pin.formulations import formulation_for
from rabbit_pin.model.dynamics import InverseDynamics
from rabbit_pin.report.atlas import atlas_figure, atlas_page
from rabbit_pin.solution import metrics
from rabbit_pin.sweep import METRIC_COLUMNS, solve_point

ROOT = Path(__file__).resolve().parent.parent
URDF = ROOT / "models" / "rabbit.urdf"
EXAMPLE_SPEC = ROOT / "models" / "rabbit_motors.toml"
#: Distinct motors per joint (so that a joint mixed up with another is seen), and hand copies:
#: joint -> (G, k_t, R, viscous, coulomb)
MOTORS = {
    "left_hip": (50.0, 0.1, 0.5, 0.1, 0.5),
    "left_knee": (40.0, 0.12, 0.6, 0.2, 0.3),
    "right_hip": (60.0, 0.08, 0.4, 0.0, 0.0),
    "right_knee": (30.0, 0.15, 0.7, 0.05, 1.0),
}
KEYS = ("gear_ratio", "torque_constant", "resistance", "viscous", "coulomb")


def motor_spec(tmp_path: Path, regeneration: bool, motors=MOTORS, extra: str = "") -> Path:
    """A spec of RABBIT with the motor table ``motors`` (joint -> values in :data:`KEYS`)."""
    text = f'urdf = "{URDF}"\n[motors]\nregeneration = {str(regeneration).lower()}\n{extra}'
    for joint, values in motors.items():
        text += f"[motors.{joint}]\n" + "".join(
            f"{k} = {v}\n" for k, v in zip(KEYS, values, strict=True)
        )
    path = tmp_path / f"motors_{regeneration}.toml"
    path.write_text(text)
    return path


# ---------------------------------------------------------------------- hand integrations
def constant_motion(stance_sign: float = 1.0):
    """A motion of constant rates dq and constant generalized forces tau (tau_v != 0) over
    0.5 s: t (N,), q, dq (N, 5) and tau (N, 5)."""
    t = np.linspace(0.0, 0.5, 11)
    q0 = np.array([0.2618, 1.3140, -1.2267, -0.0219, 0.0])
    dq = np.array([-0.15, -2.0, 1.5, 2.5, 2.0])
    tau = np.array([3.0, 40.0, -60.0, 25.0, -10.0])  # tau_v, u
    n = len(t)
    return t, q0 + t[:, None] * dq, np.tile(dq, (n, 1)), np.tile(tau, (n, 1))


def hand_joints(tau: np.ndarray, dq: np.ndarray):
    """CONVENTIONS.md's physical joints: (torque, rate) in the order stance knee, stance hip,
    swing hip, swing knee; tau_v acts on the torso (its pitch is q1 - q2 - q3)."""
    tv, u2, u3, u4, u5 = tau
    torque = np.array([u2 + tv, u3 + tv, -u4, u5])
    rate = np.array([dq[1], dq[2], -dq[3], dq[4]])
    return torque, rate


def hand_hip(q: np.ndarray) -> np.ndarray:
    """The hip in the stance frame, from the conventions' e(phi) = (sin, cos)."""
    lt = lf = 0.4
    phi1, phi2 = q[0], q[0] - q[1]
    return lt * np.array([np.sin(phi1), np.cos(phi1)]) + lf * np.array([np.sin(phi2), np.cos(phi2)])


def test_work_and_cot_of_a_constant_motion_by_hand(robot):
    """Constant torques and rates: every work is the joint powers times T, computed from the
    conventions' physical joints (tau_v on the stance joints, the swing hip's sign), and the
    COT divides the absolute work by m g |hip(T) - hip(0)|."""
    t, q, dq, tau = constant_motion()
    m = energy_metrics(robot, "left", t, q, dq, tau)
    torque, rate = hand_joints(tau[0], dq[0])
    p = torque * rate
    T = t[-1]
    assert m["work_net"] == pytest.approx(p.sum() * T, rel=1e-12)
    assert m["work_positive"] == pytest.approx(p[p > 0].sum() * T, rel=1e-12)
    assert m["work_absolute"] == pytest.approx(np.abs(p).sum() * T, rel=1e-12)
    np.testing.assert_allclose(m["work_absolute_per_joint"], np.abs(p) * T, rtol=1e-12)
    # the motors' power is tau . dq less tau_v times the torso's pitch rate
    tv, dq1 = tau[0, 0], dq[0]
    assert p.sum() == pytest.approx(tau[0] @ dq1 - tv * (dq1[0] - dq1[1] - dq1[2]), rel=1e-12)
    adv = hand_hip(q[-1]) - hand_hip(q[0])
    np.testing.assert_allclose(m["hip_advance"], adv, atol=1e-12)
    assert m["distance"] == pytest.approx(np.hypot(*adv), rel=1e-12)
    assert m["distance_horizontal"] == pytest.approx(adv[0], rel=1e-12)
    assert robot.total_mass == pytest.approx(40.0)
    cot = np.abs(p).sum() * T / (40.0 * 9.81 * np.hypot(*adv))
    assert m["cot_mechanical"] == pytest.approx(cot, rel=1e-9)
    assert "electrical_energy" not in m  # RABBIT's URDF has no motors


@pytest.mark.parametrize("stance", ["left", "right"])
@pytest.mark.parametrize("regeneration", [False, True])
def test_electrical_energy_of_a_constant_motion_by_hand(tmp_path, stance, regeneration):
    """The motor model per joint (its own motor: the stance's knee is the left or the right
    one): i = (tau + b w + c sign w) / (G k_t), P = (tau + b w + c sign w) w + R i^2, summed
    over the joints, negative P lost or returned."""
    robot = rp.load_biped(motor_spec(tmp_path, regeneration))
    t, q, dq, tau = constant_motion()
    m = energy_metrics(robot, stance, t, q, dq, tau)
    torque, rate = hand_joints(tau[0], dq[0])
    other = "right" if stance == "left" else "left"
    names = (f"{stance}_knee", f"{stance}_hip", f"{other}_hip", f"{other}_knee")
    G, kt, R, b, c = (np.array([MOTORS[n][k] for n in names]) for k in range(5))
    drive = torque + b * rate + c * np.sign(rate)
    current = drive / (G * kt)
    P = drive * rate + R * current**2
    assert (P < 0).any() and (P > 0).any()  # the flag matters here
    T = t[-1]
    drawn, returned = P[P > 0].sum() * T, -P[P < 0].sum() * T
    assert m["electrical_drawn"] == pytest.approx(drawn, rel=1e-12)
    assert m["electrical_returned"] == pytest.approx(returned, rel=1e-12)
    want = drawn - returned if regeneration else drawn
    assert m["electrical_energy"] == pytest.approx(want, rel=1e-12)
    assert m["copper_loss"] == pytest.approx((R * current**2).sum() * T, rel=1e-12)
    friction = ((b * rate + c * np.sign(rate)) * rate).sum() * T
    assert m["friction_loss"] == pytest.approx(friction, rel=1e-12)
    assert m["cot_electrical"] == pytest.approx(want / (40.0 * 9.81 * m["distance"]), rel=1e-9)


def test_solution_metrics_carry_the_energy_metrics(robot):
    """``solution.metrics`` reports them (from its inverse dynamics), with their table rows."""
    t, q, dq, tau = constant_motion()
    idd = InverseDynamics(tau, np.tile([10.0, 300.0], (len(t), 1)))
    m = metrics(robot, rp.ClimbProblem(), t, q, dq, np.zeros_like(q), idd=idd)
    own = energy_metrics(robot, "left", t, q, dq, tau)
    assert {k: m[k] for k in own} == own
    rows = energy_rows(m)
    assert [r[0] for r in rows] == [
        "work per step: positive, absolute, net [J]",
        "hip advance d, its horizontal part [m]",
        "mechanical COT |W| / (m g d)",
    ]
    assert rows[0][1] == f"{m['work_positive']:.1f}, {m['work_absolute']:.1f}, {m['work_net']:.1f}"
    assert energy_rows({"max_abs_u": [0.0] * 4}) == []  # a solution.json from before them


def test_electrical_row_says_where_the_braking_energy_goes():
    m = {"work_positive": 1.0, "work_absolute": 2.0, "work_net": 0.0, "distance": 0.45,
         "distance_horizontal": 0.4, "cot_mechanical": 0.01, "electrical_drawn": 30.0,
         "electrical_returned": 5.0, "cot_electrical": 0.2}  # fmt: skip
    lost = energy_rows({**m, "electrical_energy": 30.0})[-1]
    assert lost == ("electrical energy [J]; COT E / (m g d)", "30.0; 0.2000", "braking 5.0 J lost")
    back = energy_rows({**m, "electrical_energy": 25.0})[-1]
    assert back[2] == "braking 5.0 J returned"


# ---------------------------------------------------------------------- the motor table
def test_the_example_spec_has_motors_and_the_urdf_none():
    robot = rp.load_biped(EXAMPLE_SPEC)
    assert robot.motors is not None and not robot.motors.regeneration
    assert sorted(robot.motors.joints) == ["left_hip", "left_knee", "right_hip", "right_knee"]
    assert robot.fingerprint == rp.load_rabbit().fingerprint  # the same physics
    assert "ILLUSTRATIVE" in EXAMPLE_SPEC.read_text()
    assert rp.load_rabbit().motors is None and rp.load_biped("rabbit").motors is None


@pytest.mark.parametrize(
    ("edit", "fragments"),
    [
        (lambda m: {**m, "left_hip": (0.0, *m["left_hip"][1:])}, ("[motors.left_hip]",
                                                                 "gear_ratio = 0.0", "> 0")),
        (lambda m: {**m, "right_knee": (*m["right_knee"][:2], -0.1, 0.0, 0.0)},
         ("[motors.right_knee]", "resistance = -0.1", ">= 0")),
        (lambda m: {k: v for k, v in m.items() if k != "left_knee"},
         ("no [motors.left_knee]", "expected one table per hip and knee joint")),
        (lambda m: {**m, "left_ankle": m["left_hip"]}, ("[motors.left_ankle]",)),
    ],
)  # fmt: skip
def test_a_bad_motor_table_names_the_spec_the_table_and_the_value(tmp_path, edit, fragments):
    spec = motor_spec(tmp_path, False, edit(MOTORS))
    with pytest.raises(RobotSpecError) as info:
        rp.load_biped(spec)
    for f in (str(spec), *fragments):
        assert f in str(info.value), str(info.value)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("[motors]\nregeneration = 1\n", "regeneration = 1; expected true or false"),
        ("[motors]\n", "no joint tables"),
        ("[motors.left_hip]\ngear_ratio = 50.0\nresistance = 0.5\n", "has no torque_constant"),
        ("[motors.left_hip]\ngear_ratio = 50\ntorque_constant = 0.1\nresistance = 1\nefficiency"
         " = 0.9\n", "unknown keys ['efficiency']"),
        ("[motors.left_hip]\ngear_ratio = true\ntorque_constant = 0.1\nresistance = 1\n",
         "gear_ratio = True"),
        ("motors = 3\n", "[motors] = 3"),
    ],
)  # fmt: skip
def test_a_malformed_motor_table_is_refused_in_one_cli_line(tmp_path, capsys, text, fragment):
    spec = tmp_path / "bad.toml"
    spec.write_text(f'urdf = "{URDF}"\n{text}')
    assert main(["info", "--robot", str(spec)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert str(spec) in err[0] and fragment in err[0], err[0]


# ---------------------------------------------------------------------- the problem's cost
def test_the_cost_is_saved_only_when_not_the_default():
    p = rp.ClimbProblem()
    assert "cost" not in p.to_dict() and "cost_smoothing" not in p.to_dict()
    q = p.with_(cost="cot", cost_smoothing=0.01)
    assert q.to_dict()["cost"] == "cot" and q.to_dict()["cost_smoothing"] == 0.01
    assert rp.ClimbProblem.from_dict(q.to_dict()) == q
    with pytest.raises(InvalidArgumentError, match="cost='energy'; expected one of"):
        p.with_(cost="energy")
    for bad in (0.0, 2.0, True, "0.1"):
        with pytest.raises(InvalidArgumentError, match="cost_smoothing="):
            p.with_(cost="work", cost_smoothing=bad)


def test_the_torque_cost_keeps_its_quadrature_and_the_energy_costs_have_more(robot):
    p = rp.ClimbProblem()
    torque, work = formulation_for(robot, p), formulation_for(robot, p.with_(cost="work"))
    assert torque.energy is None and len(torque.quad_weights) == p.quadrature == 16
    assert len(work.quad_weights) == ENERGY_NODES > p.quadrature


# ---------------------------------------------------------------------- the costs' derivatives
def _problems(robot):
    return {
        "time polynomial": rp.stair_problem(robot, degree=5),
        "collocation": rp.stair_problem(robot, degree=5, zero_dynamics="collocation"),
        "periodic": rp.stair_problem(robot, degree=5, periodic=True, hip_back=0.4),
        "exact": rp.stair_problem(robot, degree=5, zero_dynamics="exact", hip_back=0.4),
        "free posture": rp.stair_problem(robot, degree=5, free_posture=True),
        "free duration": rp.stair_problem(robot, degree=5, free_duration=(0.4, 0.7)),
    }


@pytest.fixture(scope="module")
def motor_robot(tmp_path_factory):
    return rp.load_biped(motor_spec(tmp_path_factory.mktemp("motors"), False))


@pytest.mark.parametrize("cost", ["work", "electrical", "cot"])
@pytest.mark.parametrize(
    "name",
    ["time polynomial", "collocation", "periodic", "exact", "free posture", "free duration"],
)
def test_energy_cost_gradients_against_finite_differences(motor_robot, name, cost):
    """The analytic gradient of each cost in every formulation (and zero-dynamics mode)
    against central differences at a perturbed straight line, at the default smoothing
    (1.1 W: the integrand is smooth on the differences' scale, away from the kinks of the
    exact values); the Hessian approximation is symmetric positive semi-definite; "cot" is the
    work over m g d."""
    p = _problems(motor_robot)[name].with_(cost=cost)
    form = formulation_for(motor_robot, p)
    x = form.straight_line() + 0.02 * np.random.default_rng(11).normal(size=form.size)
    C, g = form.cost(x, gradient=True)
    num = fd(form.cost, x)
    assert np.abs(num - g).max() <= 1e-6 * np.abs(g).max(), (name, cost)
    H = form.cost_gauss_newton(x)
    np.testing.assert_allclose(H, H.T, rtol=1e-12, atol=1e-12 * np.abs(H).max())
    assert np.linalg.eigvalsh(H).min() >= -1e-9 * np.abs(H).max()
    if cost == "cot":
        work = formulation_for(motor_robot, p.with_(cost="work")).cost(x)
        s = form.samples(x, np.array([0.0, form.end]))
        d = np.hypot(*(hand_hip(s.q[1]) - hand_hip(s.q[0])))
        assert C == pytest.approx(work / (motor_robot.total_mass * 9.81 * d), rel=1e-12)


@pytest.mark.parametrize("cost", ["work", "electrical"])
def test_energy_cost_by_quadrature_against_a_fine_trapezoid(motor_robot, cost):
    """The smoothed cost by its Gauss-Legendre nodes, at a perturbed step, against the exact
    metric on 20 001 samples: never below it by more than the quadrature's error, never above
    by more than that and the smoothing (eps per joint, 0.011 W here) times T."""
    p = rp.stair_problem(motor_robot, degree=5).with_(cost=cost, cost_smoothing=1e-5)
    form = formulation_for(motor_robot, p)
    x = form.straight_line() + 0.02 * np.random.default_rng(5).normal(size=form.size)
    t = np.linspace(0.0, p.duration, 20001)
    s = form.samples(x, t)
    tau = motor_robot.inverse_dynamics(s.q, s.dq, s.ddq).tau
    exact = energy_metrics(motor_robot, "left", t, s.q, s.dq, tau)
    exact = exact["work_absolute" if cost == "work" else "electrical_energy"]
    eps = p.cost_smoothing * units(motor_robot, "left")[0]
    C = form.cost(x)
    assert exact * (1 - 2e-3) <= C <= exact * (1 + 2e-3) + 4 * eps * p.duration


# ---------------------------------------------------------------------- optimality order
SMALL = dict(rise=0.1, samples=11, dense_factor=4)


@pytest.fixture(scope="module")
def small_optima(robot):
    """A 10 cm climb on 11 samples, solved for the torque cost and for the work cost."""
    p = rp.stair_problem(robot, **SMALL)
    return rp.solve(p, robot, workers=1), rp.solve(p.with_(cost="work"), robot, workers=1)


def test_the_work_optimum_has_less_work_and_the_torque_optimum_the_lower_j(small_optima):
    """Each optimum is the better one under its own cost, on the dense grid (either order
    reversed means an optimizer stopped short); the work optimum records its continuation."""
    torque, work = small_optima
    assert torque.success and work.success, (torque.message, work.message)
    assert work.problem.cost == "work" and torque.problem.cost == "torque"
    assert work.metrics["work_absolute"] < torque.metrics["work_absolute"]
    assert torque.metrics["cost_trapezoid"] < work.metrics["cost_trapezoid"]
    stages = work.solver["continuation"]
    assert [s["cost"] for s in stages] == ["torque", "work", "work"]
    assert stages[0]["J"] == pytest.approx(torque.metrics["cost_trapezoid"], rel=1e-9)
    assert stages[-1]["smoothing"] == work.problem.cost_smoothing
    assert work.table_rows()[0] == (COST_LABELS["work"], f"{work.cost:.6g}", "-")


def test_the_reported_work_is_a_trapezoid_of_the_saved_samples(small_optima, ref, tmp_path):
    """The saved solution's work against the trapezoid of sum |torque x rate| over its saved
    dense samples, the torques from the independent sympy model and the joints by hand."""
    _, work = small_optima
    back = rp.Solution.load(work.save(tmp_path / "run"))
    tau, _ = ref.inverse_dynamics_batch(back.q, back.dq, back.ddq)
    power = [np.abs(np.prod(hand_joints(a, b), axis=0)).sum() for a, b in zip(tau, back.dq,
             strict=True)]  # fmt: skip
    assert back.metrics["work_absolute"] == pytest.approx(np.trapezoid(power, back.t), rel=5e-3)
    assert back.problem == work.problem and back.metrics == work.metrics


def test_a_sweep_point_has_the_cot_columns(robot):
    settings = {"robot": "rabbit", "samples": 11, "dense_factor": 4, "solver": "sqp",
                "maxiter": 300, "timeout": 300.0}  # fmt: skip
    row = solve_point({"rise": 0.1, "tread": 0.4, "duration": 0.5, "mu": 0.69}, settings)
    assert row["success"], row["message"]
    for key in ("work_absolute", "cot_mechanical", "distance"):
        assert key in METRIC_COLUMNS and row[key] == row["solution"]["metrics"][key]
    assert np.isnan(row["cot_electrical"])  # RABBIT's URDF: no motors


# ---------------------------------------------------------------------- refusals
def test_electrical_cost_without_motor_data_is_refused_in_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["climb", "--cost", "electrical", "-o", str(out), "-q"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert err[0].startswith("rabbit-pin climb: error: ")
    for words in ("cost 'electrical'", "'rabbit'", "[motors]", "rabbit_motors.toml"):
        assert words in err[0], err[0]
    assert not out.exists()


def test_electrical_cost_without_motors_is_refused_before_any_solve(robot, monkeypatch):
    import rabbit_pin.solver.driver as driver

    def no_solve(*args, **kwargs):
        raise AssertionError("a solve started")

    monkeypatch.setattr(driver, "formulation_for", no_solve)
    with pytest.raises(RobotSpecError, match="cost 'electrical' needs the motors"):
        rp.solve(rp.ClimbProblem(cost="electrical"), robot)
    with pytest.raises(RobotSpecError, match="cost 'electrical' needs the motors"):
        formulation_for(robot, rp.ClimbProblem(cost="electrical"))


# ---------------------------------------------------------------------- the atlas
def _row(rise, cost, cot, ok=True):
    return {"rise": rise, "tread": 0.4, "duration": 0.5, "mu": 0.69, "success": ok,
            "cost": cost, "cot_mechanical": cot, "message": "m"}  # fmt: skip


def test_the_atlas_page_can_colour_by_the_cot():
    """The map's dropdown recolours the feasible points by the cost or the COT (in the
    points' grid order), and the points table has a COT column."""
    rows = [_row(0.2, 495.0, 0.41), _row(0.1, 394.0, 0.30), _row(0.15, 1.0, 0.9, ok=False)]
    fig = atlas_figure(rows, {}).to_plotly_json()
    (menu,) = fig["layout"]["updatemenus"]
    by = {b["label"]: b["args"] for b in menu["buttons"]}
    assert list(by) == ["colour: cost", "colour: COT"]
    assert by["colour: COT"][0]["marker.color"] == [[0.30, 0.41]]
    assert by["colour: cost"][0]["marker.color"] == [[394.0, 495.0]]
    assert by["colour: COT"][1] == [0]  # the feasible trace
    assert fig["data"][0]["name"].startswith("feasible")
    page = atlas_page(rows, {}, "atlas")
    assert "<th>COT</th>" in page and "<td class='num'>0.41</td>" in page
    old = [{k: v for k, v in r.items() if k != "cot_mechanical"} for r in rows]
    assert "updatemenus" not in atlas_figure(old, {}).to_plotly_json()["layout"]


# ---------------------------------------------------------------------- the issue's targets
PERIODIC = ["--periodic", "--hip-back", "0.4", "--degree", "6"]


def _climb(tmp_path: Path, name: str, *argv: str) -> rp.Solution:
    out = tmp_path / name
    assert main(["climb", *argv, "-o", str(out), "-q", "--no-figures"]) == 0
    return rp.Solution.load(out)


@pytest.mark.slow
@pytest.mark.parametrize("gait", [[], PERIODIC], ids=["default climb", "periodic"])
def test_the_issues_targets_on_the_default_and_the_periodic_climb(tmp_path, ref, gait):
    """``climb --cost work`` has less absolute work than ``climb`` (the torque optimum), which
    has the lower J, both on the dense grid; the reported work is the trapezoid of sum |torque
    x rate| over the saved samples (torques from the sympy model) within 0.5 %; with the
    example motors, ``--cost electrical`` draws less electrical energy than the torque
    optimum of the same robot."""
    torque = _climb(tmp_path, "torque", *gait)
    work = _climb(tmp_path, "work", *gait, "--cost", "work")
    assert work.metrics["work_absolute"] < torque.metrics["work_absolute"]
    assert torque.metrics["cost_trapezoid"] < work.metrics["cost_trapezoid"]
    for sol in (torque, work):
        tau, _ = ref.inverse_dynamics_batch(sol.q, sol.dq, sol.ddq)
        power = [np.abs(np.prod(hand_joints(a, b), axis=0)).sum() for a, b in zip(tau, sol.dq,
                 strict=True)]  # fmt: skip
        assert sol.metrics["work_absolute"] == pytest.approx(np.trapezoid(power, sol.t), rel=5e-3)
    motors = ["--robot", str(EXAMPLE_SPEC)]
    plain = _climb(tmp_path, "motors_torque", *gait, *motors)
    electrical = _climb(tmp_path, "electrical", *gait, *motors, "--cost", "electrical")
    assert electrical.metrics["electrical_energy"] < plain.metrics["electrical_energy"]
    assert electrical.solver["continuation"][0]["electrical"] == pytest.approx(
        plain.metrics["electrical_energy"], rel=1e-9
    )
