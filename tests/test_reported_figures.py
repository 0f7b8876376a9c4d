"""What a user reads of a step (issue #30): every reported metric recomputed from the saved
dense samples by an independent route (``recompute.py``: the sympy model, a stair polyline of
its own, the URDF read as XML), on the README's default climb solved once per run, on the
golden steps re-judged by today's ``metrics``, and on motions whose only excess is negative;
the verdict of a motion feasible at the optimizer's samples but not between them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from recompute import assert_metrics_match, recompute, trapezoid

import rabbit_pin as rp
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.solution import FEASIBILITY_TOL, metrics, verdict

GOLDEN = Path(__file__).resolve().parent / "golden"
#: The limits every step is judged by; any other key of ``violations`` is a formulation's own
#: equality error, reported beside the metrics (``extra``).
LIMITS = {
    "torque",
    "speed",
    "friction",
    "normal",
    "clearance",
    "joint_range",
    "body",
    "tau_v",
    "periodicity",
    "impact",
    "liftoff",
}


def _extra(m: dict) -> dict:
    return {k: m[k] for k in m["violations"] if k not in LIMITS}


def dense_grid_size(problem: rp.ClimbProblem) -> int:
    return (problem.samples - 1) * problem.dense_factor + 1


# ---------------------------------------------------------------------- the default climb
@pytest.mark.xdist_group("default_climb")  # one solve of the climb per run
def test_the_default_climb_is_saved_and_judged_on_its_dense_grid(default_climb, ref):
    """solution.json of ``rabbit-pin climb`` holds the dense grid (401 samples from 0 to T,
    not the optimizer's 41), its q, dq, ddq are the saved polynomial's there, u, tau_v and grf
    are the sympy model's at them, and every metric is what they give."""
    code, sol, out = default_climb
    p = sol.problem
    n = dense_grid_size(p)
    assert code == 0 and n == 401 and sol.t.shape == (n,)
    assert sol.t[0] == 0.0 and sol.t[-1] == p.duration
    np.testing.assert_allclose(np.diff(sol.t), p.duration / (n - 1), rtol=1e-9)
    for got, want in zip((sol.q, sol.dq, sol.ddq), sol.polynomial.evaluate(sol.t), strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-10)
    tau, grf = ref.inverse_dynamics_batch(sol.q, sol.dq, sol.ddq)
    np.testing.assert_allclose(sol.u, tau[:, 1:], rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(sol.tau_v, tau[:, 0], rtol=1e-9, atol=1e-8)
    np.testing.assert_allclose(sol.grf, grf, rtol=1e-9, atol=1e-8)
    want = recompute(ref, p, sol.t, sol.q, sol.dq, sol.ddq, _extra(sol.metrics))
    assert_metrics_match(sol.metrics, want, "the default climb")
    # the cost: the quadrature the optimizer minimized, within 1e-4 of the dense trapezoid
    assert sol.metrics["cost_quadrature"] == sol.cost
    assert sol.cost == pytest.approx(trapezoid(np.sum(tau[:, 1:] ** 2, axis=1), sol.t), rel=1e-4)
    # what the CLI printed is the saved solution's table
    assert sol.success and sol.message.startswith("converged")
    assert json.loads((out / "solution.json").read_text())["metrics"] == sol.metrics


def test_a_dense_grid_finer_than_the_samples_is_the_one_reported(robot, ref):
    """SLSQP's climb on 9 samples, 7 times finer for the metrics: the solution has the
    57 points of the dense grid and the metrics are theirs (a short solve)."""
    problem = rp.ClimbProblem(samples=9, dense_factor=7)
    sol = rp.solve(problem, robot, solver="SLSQP", starts=1, maxiter=30)
    assert sol.t.shape == (57,) and sol.t[-1] == problem.duration
    want = recompute(ref, problem, sol.t, sol.q, sol.dq, sol.ddq, _extra(sol.metrics))
    assert_metrics_match(sol.metrics, want, "9 samples x 7")
    feasible = want["max_violation"] <= FEASIBILITY_TOL
    assert sol.success == (feasible and sol.message.startswith("converged")), sol.message


# ---------------------------------------------------------------------- golden steps, re-judged
@pytest.mark.parametrize("name", ["descend", "periodic", "exact", "calibration"])
def test_todays_metrics_of_each_golden_step(robot, ref, name):
    """The saved samples of the README's other steps judged by today's ``metrics`` equal their
    independent recomputation: the descent (its ground force pulls backward, F_x < 0), the
    periodic step (the impact's metrics are its constraints), the exact one (phase grid,
    tau_v at 1e-6) and the calibration (dense factor 1)."""
    sol = rp.Solution.load(GOLDEN / f"{name}.json")
    p = sol.problem
    assert sol.t.shape == (dense_grid_size(p),)
    extra = _extra(sol.metrics)
    got = metrics(robot, p, sol.t, sol.q, sol.dq, sol.ddq, extra)
    assert_metrics_match(got, recompute(ref, p, sol.t, sol.q, sol.dq, sol.ddq, extra), name)
    if name == "descend":
        assert sol.grf[:, 0].max() < 0.0  # F_x < 0 throughout: a lost abs() reports 0 or less


# ---------------------------------------------------------------------- negative excesses
ROOMY = dict(torque=1e4, speed=1e3, mu=1e3, normal_force=1e-6, tau_v=1e4, clearance=0.0)


def _motion(robot, z_noise: float, seed: int, n: int = 121, problem=None):
    problem = rp.ClimbProblem() if problem is None else problem
    tr = TimePolynomial(robot, problem)
    z = tr.param.straight_line() + z_noise * np.random.default_rng(seed).normal(size=tr.size)
    s = tr.motion(z, np.linspace(0.0, problem.duration, n))
    return s.t, s.q, s.dq, s.ddq


def _signed(ref, q, dq, ddq) -> dict:
    tau, grf = ref.inverse_dynamics_batch(q, dq, ddq)
    return {"torque": tau[:, 1:], "speed": dq, "tau_v": tau[:, 0], "fx": grf[:, 0], "fz": grf[:, 1]}


def _negative_only(ref, robot, kind):
    """A motion that keeps its foot pressed (F_z > 1 N) and a limit between its largest
    positive and largest negative value of ``kind`` (friction: of F_x / F_z), so that only
    the negative side exceeds it; and that side's excess over the limit."""
    for seed in range(200):
        t, q, dq, ddq = _motion(robot, 0.4, seed)
        v = _signed(ref, q, dq, ddq)
        if v["fz"].min() <= 1.0:
            continue
        x = v["fx"] / v["fz"] if kind == "friction" else v[kind]
        if -x.min() > 1.2 * max(x.max(), 0.0) + 1e-3:
            limit = 0.5 * (max(x.max(), 0.0) - x.min())
            excess = (
                float(np.max(np.abs(v["fx"]) - limit * v["fz"]))
                if kind == "friction"
                else -x.min() - limit
            )
            return (t, q, dq, ddq), limit, excess
    raise AssertionError(f"no motion of 200 whose {kind} is larger on its negative side")


@pytest.mark.parametrize("kind", ["torque", "speed", "friction", "tau_v"])
def test_a_limit_exceeded_only_on_its_negative_side_is_violated(robot, ref, kind):
    """|u|, |dq|, |F_x| / F_z and |tau_v| exceed their limit only where the value is negative:
    the step is infeasible, by the negative side's excess (a lost abs() or square would pass
    it as feasible)."""
    samples, limit, excess = _negative_only(ref, robot, kind)
    lim = rp.Limits(**{**ROOMY, {"friction": "mu"}.get(kind, kind): limit})
    problem = rp.ClimbProblem(limits=lim, zero_dynamics="bound")
    m = metrics(robot, problem, *samples)
    assert_metrics_match(m, recompute(ref, problem, *samples), kind)
    assert m["violations"][kind] == pytest.approx(excess, rel=1e-9) and excess > 0.0
    assert m["max_violation"] > FEASIBILITY_TOL


def _posture(robot, rng, condition):
    """A random posture (knees bent either way) that meets ``condition(q, points)``."""
    for _ in range(5000):
        q = rng.uniform(-1.2, 1.2, 5)
        q[[1, 4]] = rng.uniform(-0.5, 2.2, 2)
        if condition(q, robot.points(q)):
            return q
    raise AssertionError("no such posture in 5000")


def test_postures_whose_only_excess_is_negative_are_violated(robot, ref, rng):
    """At rest between lift-off and touch-down: a knee bent backward (below its range's lower
    end), a swing tibia inside the stairs (negative clearance) and a torso through them
    (negative body clearance), each a violation by its depth."""
    problem = rp.ClimbProblem(limits=rp.Limits(**ROOMY))
    st = problem.stairs

    def cut(a, b):
        return st.segment_clearance(a, b) < -0.01

    conditions = {
        "joint_range": lambda q, p: q[1] < -0.1,
        "clearance": lambda q, p: cut(p["swing_foot"], p["swing_knee"]),
        "body": lambda q, p: cut(p["hip"], p["head"]),
    }
    t = np.linspace(0.0, problem.duration, 7)
    for kind, condition in conditions.items():
        q = np.tile(np.array(problem.q_start), (7, 1))
        q[1:-1] = _posture(robot, rng, condition)
        zero = np.zeros_like(q)
        m = metrics(robot, problem, t, q, zero, zero)
        assert_metrics_match(m, recompute(ref, problem, t, q, zero, zero), kind)
        assert m["violations"][kind] > 0.01 - 1e-9, (kind, m["violations"])
        assert m["max_violation"] > FEASIBILITY_TOL


# ---------------------------------------------------------------------- between the samples
#: limit -> (metric, sign: +1 a maximum, -1 a minimum, the paper coordinate bumped)
BETWEEN = {
    "torque": ("max_abs_u_all", 1, 2),
    "friction": ("max_friction", 1, 2),
    "normal": ("min_fz", -1, 2),
    "clearance": ("min_clearance", -1, 4),
}


def _bumped_climb(joint: int, n: int = 401):
    """The golden climb with 5 cm of sin(7 pi t / T) on one coordinate (q, dq, ddq exact): its
    peaks fall between the optimizer's samples (every 10th point of the n)."""
    sol = rp.Solution.load(GOLDEN / "climb.json")
    T = sol.problem.duration
    t = np.linspace(0.0, T, n)
    q, dq, ddq = (a.copy() for a in sol.polynomial.evaluate(t))
    w = 7 * np.pi / T
    q[:, joint] += 0.05 * np.sin(w * t)
    dq[:, joint] += 0.05 * w * np.cos(w * t)
    ddq[:, joint] -= 0.05 * w**2 * np.sin(w * t)
    return t, q, dq, ddq


@pytest.mark.parametrize("kind", list(BETWEEN))
def test_a_motion_feasible_at_its_samples_but_not_between_them_is_infeasible(robot, kind):
    """A motion, with one limit set between its value at the optimizer's 41 samples and its
    value on the dense grid (10 times finer): feasible at the samples, violated between them,
    and the verdict says so, naming the limit. (The speed peaks at the step's ends here.)"""
    key, sign, joint = BETWEEN[kind]
    roomy = rp.ClimbProblem(limits=rp.Limits(**ROOMY))
    dense = _bumped_climb(joint, dense_grid_size(roomy))
    coarse = tuple(a[:: roomy.dense_factor] for a in dense)  # the samples, of the dense grid
    assert len(coarse[0]) == roomy.samples and coarse[0][-1] == roomy.duration
    a, b = metrics(robot, roomy, *coarse)[key], metrics(robot, roomy, *dense)[key]
    assert sign * (b - a) > 1e-4, (a, b)  # the dense grid sees more than the samples
    field = {"friction": "mu", "normal": "normal_force"}.get(kind, kind)
    problem = rp.ClimbProblem(limits=rp.Limits(**{**ROOMY, field: 0.5 * (a + b)}))
    at_samples, between = metrics(robot, problem, *coarse), metrics(robot, problem, *dense)
    assert at_samples["max_violation"] == 0.0, at_samples["violations"]
    assert between["violations"][kind] > 0.0 and between["max_violation"] > FEASIBILITY_TOL
    assert max(between["normalized_violations"], key=between["normalized_violations"].get) == kind
    text = verdict(True, between["max_violation"] <= FEASIBILITY_TOL, 0, "ok", between)
    assert text.startswith("converged at the samples but a limit is violated on the dense grid")
    assert f": {kind} by {between['violations'][kind]:.3g}" in text


@pytest.mark.parametrize("mode", ["bound", "exact"])
def test_each_formulations_dense_grid_spans_the_step_and_holds_its_samples(robot, mode):
    """The dense grid of either formulation runs from lift-off to touch-down (0 to T in time,
    0 to 1 in phase) with ``dense_factor`` points per sample interval, and its every
    ``dense_factor``-th point is one of the optimizer's samples: nothing is left between the
    last sample and the strike."""
    from rabbit_pin.formulations import formulation_for

    p = rp.stair_problem(robot, rise=0.2, tread=0.4, hip_back=0.4, degree=6, periodic=True)
    form = formulation_for(robot, p.with_(zero_dynamics=mode, samples=9, dense_factor=7))
    dense, end = np.asarray(form.dense_grid), form.end
    assert dense.shape == (8 * 7 + 1,)
    assert dense[0] == 0.0 and dense[-1] == end
    assert np.all(np.diff(dense) > 0.0)
    np.testing.assert_allclose(dense[::7], np.linspace(0.0, end, 9), rtol=0, atol=1e-12 * end)
    np.testing.assert_allclose(np.asarray(form.grid), dense[::7], rtol=0, atol=1e-12 * end)
