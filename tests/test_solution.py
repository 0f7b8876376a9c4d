"""Solutions (``rabbit_pin.solution``): metrics against independent models, the saved file."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from reference_model import reference_biped

import rabbit_pin as rp
from rabbit_pin.body import body_scale
from rabbit_pin.errors import SolutionFileError
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.solution import NOT_STARTED, metrics, verdict


@pytest.mark.slow
@pytest.mark.xdist_group("default_climb")
def test_metrics_recomputed_through_the_independent_model(default_climb):
    _, sol, _ = default_climb
    ref = reference_biped()
    tau, grf = ref.inverse_dynamics_batch(sol.q, sol.dq, sol.ddq)
    m = sol.metrics
    np.testing.assert_allclose(sol.u, tau[:, 1:], rtol=1e-7, atol=1e-6)
    np.testing.assert_allclose(m["max_abs_u"], np.abs(tau[:, 1:]).max(axis=0), rtol=1e-7)
    assert m["max_abs_tau_v"] == pytest.approx(np.abs(tau[:, 0]).max(), rel=1e-6, abs=1e-7)
    assert m["max_friction"] == pytest.approx(np.max(np.abs(grf[:, 0]) / grf[:, 1]), rel=1e-7)
    assert m["min_fz"] == pytest.approx(grf[:, 1].min(), rel=1e-9)
    assert m["max_abs_dq"] == pytest.approx(np.abs(sol.dq).max(), rel=1e-12)
    # the trajectory itself is the saved polynomial, and its derivatives are consistent
    q, dq, ddq = sol.polynomial.evaluate(sol.t)
    np.testing.assert_allclose(sol.q, q, atol=1e-12)
    np.testing.assert_allclose(np.gradient(sol.q, sol.t, axis=0)[1:-1], dq[1:-1], atol=2e-3)
    # the reported cost agrees with a fine trapezoid of the independent torques
    fine = np.trapezoid(np.sum(tau[:, 1:] ** 2, axis=1), sol.t)
    assert sol.cost == pytest.approx(fine, rel=1e-4)
    # clearance: the swing tibia from the reference's own points, sampled densely
    pts = [ref.points(q) for q in sol.q]
    foot = np.array([p["swing_foot"] for p in pts])
    knee = np.array([p["swing_knee"] for p in pts])
    s = np.linspace(0.0, 1.0, 4001)  # 0.1 mm apart: sampling error ~1e-7 m at 2 cm
    seg = foot[:, None] + s[:, None] * (knee - foot)[:, None]
    T = sol.problem.duration
    full = (sol.t >= 0.1 * T) & (sol.t <= 0.9 * T)
    dist = sol.problem.stairs.distance(seg).min(axis=1)
    # exact: never above any sampled point, and within the sampling's error of them (1e-4
    # before, which hid a 2e-5 error of a segment_clearance without its corner candidates)
    assert m["min_clearance"] <= dist[full].min() + 1e-12
    assert m["min_clearance"] == pytest.approx(dist[full].min(), abs=1e-6)


def test_solution_file_roundtrip_and_bad_files(robot, tmp_path):
    sol = rp.solve(rp.ClimbProblem(), robot, maxiter=2, max_rounds=1)
    assert not sol.success
    path = sol.save(tmp_path / "a")
    back = rp.Solution.load(path)
    np.testing.assert_array_equal(back.q, sol.q)
    assert back.problem == sol.problem and back.metrics == sol.metrics
    d = json.loads(path.read_text())
    assert np.array(d["q"]).shape == (len(d["t"]), 5) and np.array(d["u"]).shape[1] == 4
    with pytest.raises(SolutionFileError, match="no such file"):
        rp.Solution.load(tmp_path / "missing")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(SolutionFileError, match="not a readable"):
        rp.Solution.load(bad)
    d["q"] = d["q"][:-1]
    bad.write_text(json.dumps(d))
    with pytest.raises(SolutionFileError, match="shape"):
        rp.Solution.load(bad)


# ---------------------------------------------------------------------- metrics of made-up motions
def _motion(robot, problem, z=None, n=201):
    """(t, q, dq, ddq) of a time polynomial of ``problem`` (default: the straight line)."""
    tr = TimePolynomial(robot, problem)
    z = tr.param.straight_line() if z is None else z
    s = tr.motion(z, np.linspace(0.0, problem.duration, n))
    return s.t, s.q, s.dq, s.ddq


def test_torque_violation_counts_a_negative_torque_beyond_the_limit(robot, ref):
    """The straight-line step needs -123 N m at worst and +51 N m at most: with |u| <= 100
    the torque limit is violated by the negative torque alone."""
    t, q, dq, ddq = _motion(robot, rp.ClimbProblem())
    u = ref.inverse_dynamics_batch(q, dq, ddq)[0][:, 1:]
    assert u.min() < -100.0 and u.max() < 100.0  # only the lower bound is exceeded
    problem = rp.ClimbProblem(limits=rp.Limits(torque=100.0))
    m = metrics(robot, problem, t, q, dq, ddq)
    assert m["violations"]["torque"] == pytest.approx(-u.min() - 100.0, rel=1e-7)
    assert m["max_abs_u_all"] == pytest.approx(-u.min(), rel=1e-7)
    np.testing.assert_allclose(m["max_abs_u"], np.abs(u).max(axis=0), rtol=1e-7)
    assert m["max_violation"] >= m["violations"]["torque"] / 100.0
    # and with the limit above every |u| there is no torque violation
    roomy = rp.ClimbProblem(limits=rp.Limits(torque=150.0))
    assert metrics(robot, roomy, t, q, dq, ddq)["violations"]["torque"] == 0.0


def test_friction_metric_skips_samples_where_the_foot_pulls(robot, ref):
    """A motion whose ground force pulls the foot down (F_z < 0) at some samples: |F_x|/F_z
    is not a friction requirement there (the normal-force limit reports them), so the
    reported max friction is over the samples with F_z > 0 (independent model's grf)."""
    problem = rp.ClimbProblem()
    tr = TimePolynomial(robot, problem)
    z = tr.param.straight_line() + 0.3 * np.random.default_rng(1).normal(size=tr.size)
    t, q, dq, ddq = _motion(robot, problem, z)
    grf = ref.inverse_dynamics_batch(q, dq, ddq)[1]
    fx, fz = grf[:, 0], grf[:, 1]
    push = fz > 0.0
    assert 0 < push.sum() < len(fz)  # both kinds of samples
    expected = np.max(np.abs(fx[push]) / fz[push])
    assert np.max(np.abs(fx) / np.abs(fz)) > expected * 1.01  # |F_z| would report more
    m = metrics(robot, problem, t, q, dq, ddq)
    assert m["max_friction"] == pytest.approx(expected, rel=1e-7)
    assert m["min_fz"] == pytest.approx(fz.min(), rel=1e-7)
    assert m["violations"]["normal"] == pytest.approx(problem.limits.normal_force - fz.min())
    mu = problem.limits.mu
    assert m["violations"]["friction"] == pytest.approx(np.max(np.abs(fx) - mu * fz), rel=1e-7)
    # at the sample that pulls hardest, scale ddq (F_z is affine in it) so that F_z = 0.5 N:
    # barely pushing, a real and the largest friction requirement
    k = int(np.argmin(fz))
    f0 = ref.inverse_dynamics_batch(q[k : k + 1], dq[k : k + 1], 0.0 * ddq[k : k + 1])[1][0, 1]
    ddq[k] *= (0.5 - f0) / (fz[k] - f0)
    fx, fz = ref.inverse_dynamics_batch(q, dq, ddq)[1].T
    assert fz[k] == pytest.approx(0.5, abs=1e-6)
    push = fz > 0.0
    m = metrics(robot, problem, t, q, dq, ddq)
    assert m["max_friction"] == pytest.approx(np.max(np.abs(fx[push]) / fz[push]), rel=1e-7)
    assert m["max_friction"] == pytest.approx(abs(fx[k]) / 0.5, rel=1e-5)


def test_clearance_metric_is_the_swing_tibia_segment(robot, ref, rng):
    """Postures (not a motion) whose swing tibia stays outside the stairs: min_clearance is the
    distance of the whole foot-knee segment (from the reference model's points, sampled at
    4001 points), not of the foot; min_clearance_slack subtracts the ramped requirement."""
    problem = rp.ClimbProblem()
    st, lim, T = problem.stairs, problem.limits, problem.duration
    s = np.linspace(0.0, 1.0, 4001)
    keep, foot_d, seg_d = [], [], []
    while len(keep) < 60:
        q = rng.uniform(-1.2, 1.2, 5)
        q[[1, 4]] = rng.uniform(0.0, 2.0, 2)
        pts = ref.points(q)
        foot, knee = pts["swing_foot"], pts["swing_knee"]
        d = st.distance(foot + s[:, None] * (knee - foot)).min()
        if d > 0.0 and st.distance(foot) > d + 0.02:  # outside, closest above the foot
            keep.append(q)
            foot_d.append(st.distance(foot))
            seg_d.append(d)
    q, foot_d, seg_d = np.array(keep), np.array(foot_d), np.array(seg_d)
    n = len(q)
    t = np.linspace(0.0, T, n)
    zero = np.zeros_like(q)
    m = metrics(robot, problem, t, q, zero, zero)
    ramp = lim.clearance_ramp * T
    need = lim.clearance * np.clip(np.minimum(t, T - t) / ramp, 0.0, 1.0)
    full = (t >= ramp) & (t <= T - ramp)
    interior = (t > 0.0) & (t < T)
    assert foot_d[full].min() > seg_d[full].min() + 0.02  # the foot alone is farther
    assert m["min_clearance"] <= seg_d[full].min() + 1e-12
    assert m["min_clearance"] == pytest.approx(seg_d[full].min(), abs=1e-6)
    slack = (seg_d - need)[interior].min()
    assert m["min_clearance_slack"] == pytest.approx(slack, abs=1e-6)
    assert m["violations"]["clearance"] == pytest.approx(max(0.0, -slack), abs=1e-6)


# ---------------------------------------------------------------------- the verdict
def test_a_converged_solve_violated_on_the_dense_grid_is_not_a_success(robot, tmp_path):
    """SLSQP from one start converges on 21 samples, and one round (no dense-grid exchange)
    leaves tau_v violated between them: not a success, and the message names the limit."""
    sol = rp.solve(
        rp.ClimbProblem(samples=21), robot, solver="SLSQP", max_rounds=1, starts=1, sqp_first=False
    )
    m = sol.metrics
    assert m["max_violation"] > 1e-3
    assert sol.success is False
    assert sol.message.startswith("converged at the samples but a limit is violated")
    named = [k for k, v in m["violations"].items() if f": {k} by" in sol.message]
    assert len(named) == 1 and m["violations"][named[0]] > 0.0, sol.message
    back = rp.Solution.load(sol.save(tmp_path))
    assert back.success is False and back.message == sol.message


def test_verdict_of_each_case():
    """The limit named is the largest normalized violation (normal: 0.02 of its scale), told
    in its own units (0.5 N), not the largest physical number (friction: 2.5 N)."""
    met = {
        "violations": {"torque": 0.0, "friction": 2.5, "normal": 0.5},
        "normalized_violations": {"torque": 0.0, "friction": 0.01, "normal": 0.02},
    }
    assert verdict(True, True, 0, "ok", met) == "converged: ok"
    assert verdict(False, True, 9, "limit", met) == "optimizer did not converge (status 9): limit"
    text = verdict(False, False, 9, "limit", met)
    assert text == "optimizer did not converge (status 9): limit; at its last point normal is " + (
        "violated by 0.5"
    )
    text = verdict(True, False, 0, "ok", met, " after 2 rounds")
    assert text.endswith("dense grid after 2 rounds: normal by 0.5")
    assert verdict(True, False, 0, "ok", met).endswith("on the dense grid: normal by 0.5")
    assert verdict(True, False, NOT_STARTED, "why", met) == "not solved: why"


def test_verdict_names_the_largest_normalized_violation_of_a_motion(robot):
    """The straight-line step with |u| <= 100 N m: torque is violated by 22.9 N m and the
    tibia clearance by 0.087 m, the largest physical number is the torque's, the largest
    normalized one (the one max_violation is) the clearance's (0.087 m of a 2 cm margin)."""
    problem = rp.ClimbProblem(zero_dynamics="collocation", limits=rp.Limits(torque=100.0))
    m = metrics(robot, problem, *_motion(robot, problem))
    v, n = m["violations"], m["normalized_violations"]
    assert set(n) == set(v)
    assert max(v, key=v.get) == "torque" and max(n, key=n.get) == "clearance"
    assert m["max_violation"] == n["clearance"]
    assert n["torque"] == pytest.approx(v["torque"] / 100.0, rel=1e-12)
    assert n["clearance"] == pytest.approx(v["clearance"] / problem.limits.clearance, rel=1e-12)
    text = verdict(True, False, 0, "ok", m)
    assert text.endswith(f"on the dense grid: clearance by {v['clearance']:.3g}")


# ---------------------------------------------------------------------- the saved file
def test_saved_solution_loads_every_field_back(paper, tmp_path):
    """Every array and field of solution.json comes back exactly (a load that dropped or
    zeroed one, e.g. tau_v, would pass a round trip that compares q alone)."""
    back = rp.Solution.load(paper.save(tmp_path))
    for name in ("t", "q", "dq", "ddq", "u", "tau_v", "grf", "coefficients"):
        got, want = getattr(back, name), getattr(paper, name)
        assert got.shape == want.shape, name
        np.testing.assert_array_equal(got, want, err_msg=name)
    assert np.abs(back.tau_v).max() > 0.1  # a real tau_v, not zeros
    for name in ("success", "status", "message", "iterations", "evaluations", "wall_time",
                 "cost", "metrics", "problem", "robot", "history", "basis"):  # fmt: skip
        assert getattr(back, name) == getattr(paper, name), name
    assert json.loads(json.dumps(back.solver)) == json.loads(json.dumps(paper.solver))
    np.testing.assert_array_equal(back.polynomial.evaluate(back.t)[0], back.q)


@pytest.mark.parametrize("field", ["tau_v", "grf", "u", "dq", "ddq"])
def test_load_rejects_an_array_of_the_wrong_shape(paper, tmp_path, field):
    d = paper.to_dict()
    d[field] = d[field][:-1]
    bad = tmp_path / "solution.json"
    bad.write_text(json.dumps(d))
    with pytest.raises(SolutionFileError, match=f"'{field}' has shape"):
        rp.Solution.load(bad)


def _tibia_clearance(ref, stairs, q, n=4001):
    s = np.linspace(0.0, 1.0, n)
    out = []
    for qi in q:
        pts = ref.points(qi)
        foot, knee = pts["swing_foot"], pts["swing_knee"]
        out.append(stairs.distance(foot + s[:, None] * (knee - foot)).min())
    return np.array(out)


def test_clearance_metric_windows(robot, ref, rng):
    """min_clearance is over [ramp, T - ramp] (both ends included), the slack and the clearance
    violation over the open step (0, T): postures placed at t = 0, ramp, inside the ramp, T -
    ramp and T (t need not be uniform), closest to the stairs at the instants left out."""
    problem = rp.ClimbProblem()
    st, lim, T = problem.stairs, problem.limits, problem.duration
    ramp = lim.clearance_ramp * T  # the same expression as the metric's
    pool = []
    while len(pool) < 40:
        q = rng.uniform(-1.2, 1.2, 5)
        q[[1, 4]] = rng.uniform(0.0, 2.0, 2)
        pool.append(q)
    pool = np.array(pool)
    d = _tibia_clearance(ref, st, pool)
    pool, d = pool[d > 0.0], d[d > 0.0]
    order = np.argsort(d)  # closest first
    # the two closest at t = 0 and T (ignored), the next at the ramp ends, then one inside the
    # ramp (in the slack only), the rest in the middle
    t = np.concatenate(([0.0, T, ramp, T - ramp, 0.5 * ramp], np.linspace(0.2, 0.3, len(d) - 5)))
    pick = np.concatenate((order[:5], order[5:]))
    q, dd = pool[pick], d[pick]
    idx = np.argsort(t, kind="stable")
    t, q, dd = t[idx], q[idx], dd[idx]
    zero = np.zeros_like(q)
    m = metrics(robot, problem, t, q, zero, zero)
    full = (t >= ramp) & (t <= T - ramp)
    inner = (t > 0.0) & (t < T)
    assert full.sum() == len(d) - 3 and inner.sum() == len(d) - 2
    need = lim.clearance * np.clip(np.minimum(t, T - t) / ramp, 0.0, 1.0)
    assert m["min_clearance"] == pytest.approx(dd[full].min(), abs=1e-6)
    assert m["min_clearance"] == pytest.approx(d[order[2]], abs=1e-6)  # the one at t = ramp
    # the body's swing tibia is over the open step too: not the closest two, at 0 and T
    assert m["body_clearance"]["swing tibia"] == pytest.approx(dd[inner].min(), abs=1e-6)
    assert d[order[1]] < dd[inner].min() - 1e-6
    at_ramp, at_end = int(np.argmin(np.abs(t - ramp))), int(np.argmin(np.abs(t - (T - ramp))))
    q2 = q.copy()
    q2[[at_ramp, at_end]] = q[[at_end, at_ramp]]  # now the closer one is at T - ramp
    m2 = metrics(robot, problem, t, q2, zero, zero)
    assert m2["min_clearance"] == pytest.approx(d[order[2]], abs=1e-6)
    assert m["min_clearance_slack"] == pytest.approx((dd - need)[inner].min(), abs=1e-6)
    assert m["violations"]["clearance"] == pytest.approx(
        max(0.0, (need - dd)[inner].max()), abs=1e-6
    )


def test_joint_range_metrics_against_the_urdf_angles(robot, rng):
    """joint_range_slack and the joint-range violation from Pinocchio's joint angles of the
    configuration and the URDF limits (and limits.knee on q2, q5)."""
    problem = rp.ClimbProblem(limits=rp.Limits(knee=(0.0, 1.5)))
    n = 50
    q = rng.uniform(-1.0, 1.0, (n, 5))
    q[:, [1, 4]] = rng.uniform(-0.2, 2.4, (n, 2))
    t = np.linspace(0.0, problem.duration, n)
    zero = np.zeros_like(q)
    m = metrics(robot, problem, t, q, zero, zero)
    slack, worst = np.inf, -np.inf
    for i in range(n):
        x = robot.configuration(q[i], problem.stance)
        for leg in robot.legs.values():
            for joint, index in ((leg.hip_joint, leg.hip_index), (leg.knee_joint, leg.knee_index)):
                lim = robot.joint_limits[joint]
                slack = min(slack, x[index] - lim.lower, lim.upper - x[index])
                worst = max(worst, lim.lower - x[index], x[index] - lim.upper)
        for k in (1, 4):
            slack = min(slack, q[i, k] - 0.0, 1.5 - q[i, k])
            worst = max(worst, 0.0 - q[i, k], q[i, k] - 1.5)
    assert worst > 0.0
    assert m["joint_range_slack"] == pytest.approx(slack, abs=1e-12)
    assert m["violations"]["joint_range"] == pytest.approx(worst, abs=1e-12)
    inside = rp.ClimbProblem()
    ends = np.array([0.0, inside.duration])
    ok = metrics(robot, inside, ends, np.array([inside.q_start, inside.q_end]), zero[:2], zero[:2])
    assert ok["violations"]["joint_range"] == 0.0 and ok["joint_range_slack"] >= 0.0
    # only the two ends: no interior sample, so no clearance requirement at all
    assert ok["violations"]["clearance"] == 0.0 and ok["min_clearance_slack"] == 0.0


def test_tau_v_periodic_and_extra_violations_and_their_scales(robot, ref, paper):
    """The tau_v violation against the mode's bound ("bound": limits.tau_v, "exact": 1e-6 N m,
    "collocation": none), the periodic violations and a formulation's extra equality, each
    normalized by its scale in max_violation."""
    t, q, dq, ddq = paper.t, paper.q, paper.dq, paper.ddq
    tv = np.abs(ref.inverse_dynamics_batch(q, dq, ddq)[0][:, 0]).max()
    base = paper.problem.with_(limits=rp.Limits(tau_v=0.5))
    for mode, bound in (("bound", 0.5), ("exact", 1e-6)):
        m = metrics(robot, base.with_(zero_dynamics=mode), t, q, dq, ddq)
        assert m["violations"]["tau_v"] == pytest.approx(max(0.0, tv - bound), rel=1e-6)
    m = metrics(robot, base.with_(zero_dynamics="collocation"), t, q, dq, ddq)
    assert "tau_v" not in m["violations"]
    per = base.with_(periodic=True)
    m = metrics(robot, per, t, q, dq, ddq, {"duration_error": -0.01})
    assert m["duration_error"] == -0.01 and m["violations"]["duration_error"] == 0.01
    v, lim, M = m["violations"], per.limits, robot.total_mass
    scales = {
        "torque": lim.torque, "speed": lim.speed, "friction": M * 9.81, "normal": M * 9.81,
        "clearance": max(lim.clearance, 1e-3), "joint_range": 1.0, "tau_v": 1.0,
        "periodicity": 1.0, "impact": M, "liftoff": 1.0, "duration_error": 1.0,
        "body": body_scale(per),
    }  # fmt: skip
    assert set(v) == set(scales)
    assert m["max_violation"] == pytest.approx(max(v[k] / scales[k] for k in v), rel=1e-12)
    assert v["periodicity"] > 1.0  # the paper's step does not repeat
    assert m["max_violation"] == pytest.approx(v["periodicity"], rel=1e-12)
    # an admissible strike (a wide cone): no impact violation
    wide = metrics(robot, per.with_(limits=rp.Limits(mu=10.0, tau_v=0.5)), t, q, dq, ddq)
    assert wide["impact_impulse"][1] > 1e-3 and wide["violations"]["impact"] == 0.0
    # the impact violation alone, normalized by the robot's mass
    strike = rp.Limits(mu=1e-3, tau_v=0.5)
    m = metrics(robot, per.with_(limits=strike), t, q, dq, ddq)
    F = m["impact_impulse"]
    assert m["violations"]["impact"] == pytest.approx(
        max(0.0, 1e-3 - F[1], abs(F[0]) - 1e-3 * F[1]), rel=1e-9
    )


@pytest.mark.parametrize(
    ("limits", "key", "scale"),
    [
        ({"mu": 0.05}, "friction", 40.0 * 9.81),
        ({"normal_force": 2000.0}, "normal", 40.0 * 9.81),
        ({"clearance": 0.3}, "clearance", 0.3),
        ({"knee": (0.8, 1.0)}, "joint_range", 0.2),  # the knee range's width
        ({"tau_v": 0.01}, "tau_v", 1.0),
        ({"torque": 20.0}, "torque", 20.0),
        ({"speed": 2.0}, "speed", 2.0),
    ],
)
def test_max_violation_normalizes_each_limit(robot, paper, limits, key, scale):
    """One limit of the paper's step made violated at a time: max_violation is its violation
    over its scale (torque and speed by their limit, forces by the weight, clearance by the
    margin, tau_v by 1 N m, a joint range by its width, as the optimizer's rows are)."""
    p = paper.problem.with_(limits=rp.Limits(**limits))
    m = metrics(robot, p, paper.t, paper.q, paper.dq, paper.ddq)
    v = m["violations"]
    assert v[key] > 0.0
    assert m["max_violation"] == pytest.approx(v[key] / scale, rel=1e-12)


def test_joint_range_metrics_of_bolt(bolt, rng):
    """Bolt's joint angles are offset from the paper's (theta = A q + theta0, theta0 != 0):
    the joint-range slack and violation against Pinocchio's angles of its configurations."""
    problem = rp.stair_problem(bolt, rise=0.05, tread=0.10, limits=rp.limits_for(bolt))
    problem = problem.with_(limits=dataclasses.replace(problem.limits, knee=None))  # URDF only
    n = 40
    q = rng.uniform(-1.0, 1.0, (n, 5))
    q[:, [1, 4]] = rng.uniform(-0.3, 0.0, (n, 2))  # the hips, offset, are the widest angles
    t = np.linspace(0.0, problem.duration, n)
    zero = np.zeros_like(q)
    m = metrics(bolt, problem, t, q, zero, zero)
    slack, worst = np.inf, -np.inf
    for i in range(n):
        x = bolt.configuration(q[i], problem.stance)
        for leg in bolt.legs.values():
            for joint, index in ((leg.hip_joint, leg.hip_index), (leg.knee_joint, leg.knee_index)):
                lim = bolt.joint_limits[joint]
                slack = min(slack, x[index] - lim.lower, lim.upper - x[index])
                worst = max(worst, lim.lower - x[index], x[index] - lim.upper)
    assert m["joint_range_slack"] == pytest.approx(slack, abs=1e-12)
    assert m["violations"]["joint_range"] == pytest.approx(max(worst, 0.0), abs=1e-12)


@pytest.mark.parametrize("fmt", ["rabbit_pin.solution/2", None])
def test_load_rejects_another_format(paper, tmp_path, fmt):
    d = paper.to_dict()
    if fmt is None:
        del d["format"]
    else:
        d["format"] = fmt
    bad = tmp_path / "solution.json"
    bad.write_text(json.dumps(d))
    with pytest.raises(SolutionFileError, match="field 'format'"):
        rp.Solution.load(bad)
    bad.write_text(json.dumps([d]))  # not an object at all
    with pytest.raises(SolutionFileError, match="not a rabbit_pin solution"):
        rp.Solution.load(bad)


def test_load_of_an_older_file_without_robot_history_or_basis(paper, tmp_path):
    """A solution.json written before the robot, the history and the basis were recorded
    loads with their defaults: RABBIT, no history, polynomials in time."""
    d = paper.to_dict()
    for key in ("robot", "history"):
        del d[key]
    del d["coefficients"]["basis"]
    path = tmp_path / "solution.json"
    path.write_text(json.dumps(d))
    back = rp.Solution.load(path)
    assert back.robot == "rabbit" and back.history == []
    assert back.basis == "bernstein in s = t/T, shape (5, degree+1)"
    np.testing.assert_array_equal(back.polynomial.evaluate(back.t)[0], paper.q)


@pytest.mark.parametrize("field", ["q", "tau_v", "coefficients"])
def test_load_rejects_non_finite_values(paper, tmp_path, field):
    d = paper.to_dict()
    if field == "coefficients":
        d["coefficients"]["bernstein"][0][1] = float("nan")
    elif field == "tau_v":
        d["tau_v"][3] = float("inf")
    else:
        d["q"][2][1] = float("nan")
    bad = tmp_path / "solution.json"
    bad.write_text(json.dumps(d))  # Python's json writes NaN and Infinity
    with pytest.raises(SolutionFileError, match=f"'{field}' holds NaN or infinite values"):
        rp.Solution.load(bad)


def test_a_strike_without_impulse_violates_the_impact_limit(robot):
    """A periodic step whose last velocity gives the strike no impulse at all (dq(T) in the
    null space of the impulse map): F = 0 is inside the friction cone but does not press the
    foot on the tread, so the impact violation is MIN_IMPULSE - F_z."""
    from rabbit_pin.model.impact import ImpactMap
    from rabbit_pin.transition import MIN_IMPULSE

    p = rp.ClimbProblem(periodic=True)
    t, q, dq, ddq = _motion(robot, p)
    K = ImpactMap.at(robot, q[-1], p.stance).K
    dq[-1] = 2.0 * np.linalg.svd(K)[2][-1]  # K dq = 0
    m = metrics(robot, p, t, q, dq, ddq)
    F = m["impact_impulse"]
    assert abs(F[0]) < 1e-9 and abs(F[1]) < 1e-9
    assert m["violations"]["impact"] == pytest.approx(MIN_IMPULSE - F[1], rel=1e-6)
    assert m["normalized_violations"]["impact"] == pytest.approx(
        (MIN_IMPULSE - F[1]) / robot.total_mass, rel=1e-6
    )


def test_robot_and_basis_come_back_and_default_for_older_files(paper, tmp_path):
    """The robot's name and the coefficients' basis round-trip through solution.json; a file
    written before they were saved loads as RABBIT's time polynomial."""
    from rabbit_pin.formulations.phase import PHASE_BASIS
    from rabbit_pin.solution import TIME_BASIS

    phase = {"c": [1.0, 0.0, 0.0, 0.0, 0.0], "theta_plus": 0.1, "theta_minus": 0.4}
    other = dataclasses.replace(  # a name alone: no robot record (as files before it)
        paper, robot="bolt", basis=PHASE_BASIS, solver={**paper.solver, "phase": phase},
        robot_model=None,
    )  # fmt: skip
    back = rp.Solution.load(other.save(tmp_path / "other"))
    assert back.robot == "bolt" and back.basis == PHASE_BASIS
    d = json.loads((tmp_path / "other" / "solution.json").read_text())
    del d["robot"], d["coefficients"]["basis"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(d))
    back = rp.Solution.load(old)
    assert back.robot == "rabbit" and back.basis == TIME_BASIS


# ---------------------------------------------------------------------- metrics by hand
def test_metrics_of_given_forces_by_hand(robot):
    """``idd``, the inverse dynamics the caller has, is what the metrics are of: made-up
    torques and ground forces give their maxima, the friction over the samples where the foot
    pushes (F_z > 0; not where F_z = 0), the trapezoid of sum u^2 on the samples' own (not
    unit) spacing and each violation, 0 when its limit is met."""
    from rabbit_pin.model.dynamics import InverseDynamics

    problem = rp.ClimbProblem()
    lim = problem.limits
    t, q, dq, ddq = _motion(robot, problem, n=5)
    assert np.abs(dq).max() < lim.speed  # the speed limit is met
    tau = np.array(
        [
            [0.5, 10.0, -20.0, 30.0, -40.0],
            [-0.7, 50.0, 60.0, -70.0, 80.0],
            [0.2, -90.0, 100.0, 110.0, -120.0],
            [0.0, 1.0, 2.0, 3.0, 4.0],
            [0.1, -5.0, 6.0, -7.0, 8.0],
        ]
    )
    grf = np.array([[10.0, 200.0], [-30.0, 100.0], [5.0, 50.0], [2.0, 400.0], [-1.0, 300.0]])
    idd = InverseDynamics(tau=tau, grf=grf)
    m = metrics(robot, problem, t, q, dq, ddq, idd=idd)
    assert m["max_abs_u"] == [90.0, 100.0, 110.0, 120.0]
    assert m["max_abs_u_all"] == 120.0
    assert m["max_abs_tau_v"] == 0.7
    assert m["max_abs_dq"] == pytest.approx(np.abs(dq).max(), rel=1e-12)
    assert m["max_friction"] == pytest.approx(0.3, rel=1e-12)  # 30 / 100
    assert m["min_fz"] == 50.0
    h = problem.duration / 4  # the samples' spacing
    f = [10**2 + 20**2 + 30**2 + 40**2, 50**2 + 60**2 + 70**2 + 80**2,
         90**2 + 100**2 + 110**2 + 120**2, 1 + 4 + 9 + 16, 25 + 36 + 49 + 64]  # fmt: skip
    cost = h * (f[0] / 2 + f[1] + f[2] + f[3] + f[4] / 2)
    assert m["cost_trapezoid"] == pytest.approx(cost, rel=1e-12)
    v = m["violations"]
    assert v["torque"] == v["speed"] == v["friction"] == v["normal"] == 0.0  # all met
    # a sample where F_z = 0 exactly: no friction ratio there (the others' largest is
    # reported), but the friction and normal-force limits are violated by it
    grf[3] = [3.0, 0.0]
    low = rp.ClimbProblem(limits=rp.Limits(torque=100.0))
    m = metrics(robot, low, t, q, dq, ddq, idd=InverseDynamics(tau=tau, grf=grf))
    assert m["max_friction"] == pytest.approx(0.3, rel=1e-12)
    assert m["min_fz"] == 0.0
    assert m["violations"]["friction"] == pytest.approx(3.0, rel=1e-12)  # |3| - mu 0
    assert m["violations"]["normal"] == pytest.approx(lim.normal_force, rel=1e-12)
    assert m["violations"]["torque"] == pytest.approx(20.0, rel=1e-12)  # 120 - 100


def test_boundary_error_is_the_larger_end_error(robot):
    """boundary_error is the largest |q(0) - q_start| or |q(T) - q_end| over the joints: 0 for
    the straight line between them, then the error put at either end."""
    problem = rp.ClimbProblem()
    t, q, dq, ddq = _motion(robot, problem, n=11)
    np.testing.assert_array_equal(q[0], problem.q_start)
    np.testing.assert_array_equal(q[-1], problem.q_end)
    assert metrics(robot, problem, t, q, dq, ddq)["boundary_error"] == 0.0
    start, end = q.copy(), q.copy()
    start[0, 2] += 0.03
    start[-1, 1] -= 0.01
    end[0, 4] -= 0.01
    end[-1, 3] += 0.05
    assert metrics(robot, problem, t, start, dq, ddq)["boundary_error"] == pytest.approx(0.03)
    assert metrics(robot, problem, t, end, dq, ddq)["boundary_error"] == pytest.approx(0.05)


def test_liftoff_violation_of_a_foot_that_does_not_lift(robot):
    """The periodic straight-line step: the old stance foot moves down at lift-off (speed
    -0.11 m/s), violating the lift-off limit by MIN_LIFTOFF_SPEED - that speed."""
    from rabbit_pin.transition import MIN_LIFTOFF_SPEED

    problem = rp.ClimbProblem(periodic=True)
    m = metrics(robot, problem, *_motion(robot, problem, n=21))
    assert m["liftoff_speed"] < 0.0
    assert m["violations"]["liftoff"] == pytest.approx(MIN_LIFTOFF_SPEED - m["liftoff_speed"])
    assert m["normalized_violations"]["liftoff"] == m["violations"]["liftoff"]  # scale 1


def _lopsided(tmp_path, side):
    """RABBIT with a 0.45 m tibia on ``side`` (the other 0.40 m)."""
    from pathlib import Path

    text = (Path(__file__).parent.parent / "models" / "rabbit.urdf").read_text()
    i = text.index(f'<joint name="{side}_foot_joint"')
    text = text[:i] + text[i:].replace('xyz="0 0 -0.4"', 'xyz="0 0 -0.45"', 1)
    path = tmp_path / f"{side}.urdf"
    path.write_text(text)
    return rp.load_rabbit(path)


def test_metrics_are_of_the_problems_stance(robot, tmp_path):
    """A right stance of a robot with a longer right tibia is the mirror image of a left
    stance of the robot with a longer left tibia: the same torques and ground forces (and not
    those of the right-tibia robot standing on its left leg)."""
    right, left = _lopsided(tmp_path, "right"), _lopsided(tmp_path, "left")
    problem = rp.ClimbProblem()
    motion = _motion(robot, problem, n=11)
    mr = metrics(right, problem.with_(stance="right"), *motion)
    ml = metrics(left, problem, *motion)
    np.testing.assert_allclose(mr["max_abs_u"], ml["max_abs_u"], rtol=1e-9)
    assert mr["min_fz"] == pytest.approx(ml["min_fz"], rel=1e-9)
    wrong = metrics(right, problem, *motion)
    assert np.max(np.abs(np.subtract(wrong["max_abs_u"], mr["max_abs_u"]))) > 1e-3


def test_violation_scales_of_each_limit(robot):
    """Each limit's scale: torque and speed their limit, the forces the weight, the clearance
    (and the body) the margin but at least 1 mm, joint ranges and the torso's range 1 rad, the
    impact the mass."""
    from rabbit_pin.solution import violation_scales

    M = robot.total_mass
    for clearance, margin in ((0.03, 0.03), (1e-4, 1e-3)):
        lim = rp.Limits(torque=120.0, speed=8.0, clearance=clearance)
        got = violation_scales(robot, rp.ClimbProblem(limits=lim))
        assert got == {
            "torque": 120.0, "speed": 8.0, "friction": M * 9.81, "normal": M * 9.81,
            "clearance": margin, "joint_range": 1.0, "torso": 1.0, "body": margin, "impact": M,
        }  # fmt: skip


# ---------------------------------------------------------------------- where it is saved
def test_save_to_a_json_name_or_a_directory_and_load_either(paper, tmp_path):
    """``save`` writes a path ending in .json as that file (its folder created), and anything
    else, a directory named x.json too, as the directory's solution.json; ``load`` reads the
    file or the directory holding it."""
    named = paper.save(tmp_path / "new" / "mine.json")
    assert named == tmp_path / "new" / "mine.json" and named.is_file()
    assert rp.Solution.load(named).metrics == paper.metrics
    (tmp_path / "d.json").mkdir()
    inside = paper.save(tmp_path / "d.json")
    assert inside == tmp_path / "d.json" / "solution.json" and inside.is_file()
    assert rp.Solution.load(tmp_path / "d.json").metrics == paper.metrics
    folder = paper.save(tmp_path / "run")
    assert folder == tmp_path / "run" / "solution.json"
    back = rp.Solution.load(tmp_path / "run")
    np.testing.assert_array_equal(back.q, paper.q)
    assert back.problem == paper.problem


def test_save_refuses_an_unusable_path_naming_the_solution(paper, tmp_path):
    """An OutputError that says what could not be written (the solution), not a bare OSError:
    a .json file below a regular file, a directory that is a regular file."""
    from rabbit_pin.errors import OutputError

    blocker = tmp_path / "plain"
    blocker.write_text("a file")
    with pytest.raises(OutputError, match="is not a directory; cannot write the solution x.json"):
        paper.save(blocker / "x.json")
    with pytest.raises(OutputError, match="expected a directory for the solution$"):
        paper.save(blocker)


def test_saved_monomial_coefficients_are_the_papers_alpha(paper, tmp_path):
    """solution.json's ``coefficients.monomial`` (docs/coordinates.md): q_k(t) = sum_i
    alpha[k, i] t^i, t in seconds, the saved q at the saved t."""
    d = json.loads(paper.save(tmp_path).read_text())
    alpha = np.array(d["coefficients"]["monomial"])
    assert alpha.shape == (5, paper.problem.degree + 1)
    t = np.array(d["t"])
    q = np.stack([np.polynomial.polynomial.polyval(t, a) for a in alpha], axis=1)
    np.testing.assert_allclose(q, np.array(d["q"]), atol=1e-9)


def test_history_comes_back_from_the_file(paper, tmp_path):
    """The solver's history (one record per round) is saved and loaded, not dropped."""
    history = [{"round": 1, "samples": 41, "max_violation": 0.25}, {"round": 2, "samples": 81}]
    sol = dataclasses.replace(paper, history=history)
    back = rp.Solution.load(sol.save(tmp_path))
    assert back.history == history


def test_a_file_of_whole_numbers_loads_as_float_arrays(paper, tmp_path):
    """JSON does not tell 1 from 1.0 (another writer may write 2.0 as 2): every array of a
    file whose numbers are all whole loads as floats, as from any other file."""
    d = json.loads(json.dumps(paper.to_dict()))  # a copy: the session's solution stays as is
    for key in ("t", "q", "dq", "ddq", "u", "tau_v", "grf"):  # 51 samples: T = 50 s at most
        d[key] = np.rint(np.array(d[key][:51]) * 10.0).astype(int).tolist()
    d["t"] = list(range(len(d["t"])))
    d["problem"]["duration"] = len(d["t"]) - 1  # t runs from 0 to the duration
    for key, values in (("max_abs_u", "u"), ("max_abs_dq", "dq"), ("max_abs_tau_v", "tau_v")):
        extreme = np.abs(np.array(d[values])).max(axis=0 if key == "max_abs_u" else None)
        d["metrics"][key] = extreme.tolist()  # the metrics of the samples in the file
    d["metrics"]["min_fz"] = int(np.array(d["grf"])[:, 1].min())
    d["coefficients"]["bernstein"] = np.rint(paper.coefficients).astype(int).tolist()
    path = tmp_path / "solution.json"
    path.write_text(json.dumps(d))
    assert '"t": [0, 1, 2' in path.read_text()  # whole numbers in the file
    back = rp.Solution.load(path)
    for name in ("t", "q", "dq", "ddq", "u", "tau_v", "grf", "coefficients"):
        arr = getattr(back, name)
        assert arr.dtype == np.float64, name
    np.testing.assert_array_equal(back.q, np.rint(paper.q[:51] * 10.0))
    back.tau_v[0] += 0.5  # float arithmetic in place (an int array would refuse)
    assert back.tau_v[0] == np.rint(paper.tau_v[0] * 10.0) + 0.5


def test_write_atomically_writes_utf8_whatever_the_locale(tmp_path, monkeypatch):
    """write_atomically (also the report pages' and the sweep's writer) writes UTF-8, also where
    the locale's encoding is another (simulated: Latin-1 for text opened without one)."""
    import io

    from rabbit_pin.solution import write_atomically

    monkeypatch.setattr(io, "text_encoding", lambda enc, stacklevel=2: enc or "latin-1")
    text = "cost J [N²·m²·s] ≤ 5986.22 — é"
    path = write_atomically(tmp_path / "page.html", text)
    assert path == tmp_path / "page.html"
    assert path.read_bytes() == text.encode("utf-8")
    assert [p.name for p in tmp_path.iterdir()] == ["page.html"]  # no temporary file left


# ---------------------------------------------------------------------- the table
#: Metrics chosen by hand (not a solve), and the rows Solution.table_rows gives for them with the
#: limits of _table_solution: each value rounded as the table prints it, beside its limit.
TABLE_METRICS = {
    "max_abs_u": [12.34, 150.06, 7.0, 98.76], "max_abs_dq": 4.56789, "max_friction": 0.612345,
    "min_fz": 25.678, "max_abs_tau_v": 0.000123456, "min_clearance": 0.0212345,
    "min_body_clearance": 0.0123456, "min_body_clearance_segment": "torso",
    "boundary_error": 1.234e-9, "periodicity_residual": 0.0345,
    "impact_impulse": [-1.234, 5.678], "impact_friction": 0.21732, "liftoff_speed": 0.1234,
    "max_violation": 2.5e-7,
}  # fmt: skip
TABLE_ROWS = [
    ("cost J [N^2 m^2 s]", "5986.22", "-"),
    ("max |u| per joint [N m]", "12.3 150.1 7.0 98.8", "<= 140"),
    ("max |dq| [rad/s]", "4.568", "<= 12"),
    ("max friction |Fx|/Fz", "0.6123", "<= 0.7"),
    ("min Fz [N]", "25.68", ">= 30"),
    ("max |tau_v| [N m]", "0.0001235", "<= 1"),
    ("min clearance [m]", "0.0212", ">= 0.025"),
    ("min body clearance [m] (segment)", "0.0123 (torso)", ">= 0 (no segment inside the stairs)"),
    ("boundary error [rad]", "1.23e-09", "0"),
    ("periodicity |dq(0) - dq+| [rad/s]", "3.45e-02", "0 (periodic)"),
    ("impact impulse Fx, Fz [N s]; |Fx|/Fz", "-1.23, 5.68; 0.217", "Fz > 0, <= 0.7"),
    ("old stance foot lift-off speed [m/s]", "0.123", "> 0"),
    ("max violation (normalized)", "2.50e-07", "0"),
    ("iterations / wall time", "42 / 3.14 s", "-"),
]


def _table_solution(periodic=True, metrics=TABLE_METRICS):
    lim = rp.Limits(torque=140.0, speed=12.0, mu=0.7, normal_force=30.0, clearance=0.025)
    z, problem = np.zeros((3, 5)), rp.ClimbProblem(limits=lim, periodic=periodic)
    return rp.Solution(
        success=True, status=0, message="ok", iterations=42, evaluations={}, wall_time=3.14159,
        cost=5986.2154321, metrics=dict(metrics), problem=problem,
        solver={}, coefficients=np.zeros((5, 7)), t=np.zeros(3), q=z, dq=z, ddq=z, u=z[:, :4],
        tau_v=np.zeros(3), grf=z[:, :2],
    )  # fmt: skip


def test_table_rows_of_known_metrics():
    """Each metric with its value (rounded as printed) and its limit; the impact rows required
    of a periodic step only; the impact and body rows absent for a solution.json from before
    those metrics."""
    assert _table_solution().table_rows() == TABLE_ROWS
    free = [(a, b, "not required") if a.startswith(("periodicity", "impact", "old")) else (a, b, c)
            for a, b, c in TABLE_ROWS]  # fmt: skip
    assert _table_solution(periodic=False).table_rows() == free
    old = {k: v for k, v in TABLE_METRICS.items() if k not in ("periodicity_residual",
           "impact_impulse", "impact_friction", "liftoff_speed")}  # fmt: skip
    rows = [r for r in TABLE_ROWS if not r[0].startswith(("periodicity", "impact", "old"))]
    assert _table_solution(metrics=old).table_rows() == rows
    del old["min_body_clearance"], old["min_body_clearance_segment"]
    assert _table_solution(metrics=old).table_rows() == rows[:7] + rows[8:]


def test_table_aligns_the_rows_under_a_header():
    """The table: a header, a rule as long as it, and the rows in three columns, each as wide as
    its longest entry plus two spaces."""
    expected = [
        "metric                                this solution        paper / limit",
        "------------------------------------------------------------------------",
        "cost J [N^2 m^2 s]                    5986.22              -",
        "max |u| per joint [N m]               12.3 150.1 7.0 98.8  <= 140",
        "max |dq| [rad/s]                      4.568                <= 12",
        "max friction |Fx|/Fz                  0.6123               <= 0.7",
        "min Fz [N]                            25.68                >= 30",
        "max |tau_v| [N m]                     0.0001235            <= 1",
        "min clearance [m]                     0.0212               >= 0.025",
        "min body clearance [m] (segment)      0.0123 (torso)       >= 0 (no segment inside "
        "the stairs)",
        "boundary error [rad]                  1.23e-09             0",
        "periodicity |dq(0) - dq+| [rad/s]     3.45e-02             0 (periodic)",
        "impact impulse Fx, Fz [N s]; |Fx|/Fz  -1.23, 5.68; 0.217   Fz > 0, <= 0.7",
        "old stance foot lift-off speed [m/s]  0.123                > 0",
        "max violation (normalized)            2.50e-07             0",
        "iterations / wall time                42 / 3.14 s          -",
    ]
    assert _table_solution().table() == "\n".join(expected)
