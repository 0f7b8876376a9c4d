"""Invariants that hold for any input, checked with hypothesis (issue #30): signed distances
against dense sampling, the impact's momentum balance, relabeling applied twice, every
analytic Jacobian against finite differences at random states, and the metrics' invariance
under the order of the samples.

The examples are drawn deterministically (``derandomize``; the profile is in conftest.py), so
CI sees the same ones every run.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import fd
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from recompute import assert_metrics_match, point_distance, recompute

import rabbit_pin as rp
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.model import other_leg
from rabbit_pin.solution import metrics

STANCES = st.sampled_from(["left", "right"])


def floats(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def vectors(n: int, lo: float, hi: float):
    return arrays(np.float64, n, elements=floats(lo, hi))


#: Stairs: treads 5 cm to 80 cm, rises from -30 cm (a descent) to +30 cm.
stairs = st.builds(rp.Stairs, tread=floats(0.05, 0.8), rise=floats(-0.3, 0.3))
#: Postures: every angle within 1.2 rad, the knees bent the human way or slightly back.
postures = arrays(np.float64, 5, elements=floats(-1.2, 1.2))
velocities = vectors(5, -4.0, 4.0)


# ---------------------------------------------------------------------- signed distances
@given(stairs, arrays(np.float64, (40, 2), elements=floats(-2.0, 2.0)))
def test_the_point_distance_is_the_distance_to_the_stair_surface(s, p):
    """``Stairs.distance`` is the signed distance to the surface (a polyline built here from
    CONVENTIONS' treads and risers): negative exactly inside the solid."""
    np.testing.assert_allclose(s.distance(p), point_distance(p, s.tread, s.rise), atol=1e-12)


@given(stairs, vectors(2, -1.5, 1.5), vectors(2, -1.5, 1.5))
def test_the_segment_clearance_is_the_least_distance_along_the_segment(s, a, b):
    """``segment_clearance`` (exact) is never above the distance of any of 2001 points of the
    segment and within the sampling's error of their least (the distance is 1-Lipschitz);
    ``least_segment_clearance`` of one segment is the same number."""
    f = np.linspace(0.0, 1.0, 2001)[:, None]
    sampled = point_distance(a + f * (b - a), s.tread, s.rise)
    exact = float(s.segment_clearance(a, b))
    spacing = float(np.hypot(*(b - a))) / 2000
    assert exact <= sampled.min() + 1e-12
    assert exact >= sampled.min() - 0.5 * spacing - 1e-12
    assert s.least_segment_clearance(a[None], b[None]) == pytest.approx(exact, abs=1e-12)


# ---------------------------------------------------------------------- the impact
def _momentum(robot, x, v, point) -> tuple[np.ndarray, float]:
    """Linear momentum (x, z) and angular momentum about +y at ``point`` (x, z), Pinocchio."""
    data = robot.model.createData()
    hg = pin.computeCentroidalMomentum(robot.model, data, x, v)
    r = data.com[0] - np.array([point[0], 0.0, point[1]])
    return hg.linear[[0, 2]], float(hg.angular[1] + np.cross(r, hg.linear)[1])


@given(postures, velocities, STANCES, st.booleans())
def test_the_impact_conserves_the_momentum_about_the_striking_foot(
    robot, lopsided, q, dq, stance, lop
):
    """For any pre-impact state: the striking foot is at rest after the strike, the angular
    momentum about it is conserved and the linear momentum jumps by the impulse (both robots:
    RABBIT and the one whose legs differ)."""
    bot = lopsided if lop else robot
    imp = bot.impact(q, dq, stance)
    foot = bot.points(q, stance)["swing_foot"]
    p0, l0 = _momentum(bot, imp.q_pin, imp.v_minus, foot)
    p1, l1 = _momentum(bot, imp.q_pin, imp.v_plus, foot)
    scale = max(1.0, abs(l0), float(np.abs(p0).max()))
    assert l1 == pytest.approx(l0, abs=1e-9 * scale)
    np.testing.assert_allclose(p1 - p0, imp.impulse, atol=1e-9 * scale)
    new = bot.legs[other_leg(stance)].foot_frame
    data = bot.model.createData()
    pin.forwardKinematics(bot.model, data, imp.q_pin, imp.v_plus)
    pin.updateFramePlacements(bot.model, data)
    v = pin.getFrameVelocity(
        bot.model, data, bot.model.getFrameId(new), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )
    np.testing.assert_allclose(v.linear, 0.0, atol=1e-9 * scale)


# ---------------------------------------------------------------------- relabeling
@given(postures, STANCES, st.booleans())
def test_relabeling_twice_is_the_identity(robot, lopsided, q, stance, lop):
    """The same posture seen from the other leg and back is the posture, for either stance
    and for legs that differ; for RABBIT the relabeled posture is CONVENTIONS' q+."""
    bot = lopsided if lop else robot
    once = bot.relabel(q, stance)
    np.testing.assert_allclose(bot.relabel(once, other_leg(stance)), q, atol=1e-12)
    if not lop:
        phi5 = q[0] - q[1] - q[2] - q[3] + q[4]
        np.testing.assert_allclose(once, [phi5, q[4], -q[3], -q[2], q[1]], atol=1e-12)


# ---------------------------------------------------------------------- Jacobians
@given(postures, velocities, vectors(5, -30.0, 30.0), STANCES)
def test_inverse_dynamics_derivatives_against_finite_differences(lopsided, q, dq, ddq, stance):
    """d tau and d grf by q, dq and ddq at any state of the robot whose legs differ."""
    out = lopsided.inverse_dynamics(q, dq, ddq, stance, derivatives=True)
    args = [q, dq, ddq]
    for k, name in enumerate(("q", "v", "a")):

        def f(x, k=k):
            a = list(args)
            a[k] = x
            res = lopsided.inverse_dynamics(*a, stance)
            return np.concatenate((res.tau, res.grf))

        num = fd(f, args[k])
        ana = np.concatenate((getattr(out, f"dtau_d{name}"), getattr(out, f"dgrf_d{name}")))
        assert np.abs(num - ana).max() <= 1e-6 * max(1.0, np.abs(num).max()), name


POINTS = ("stance_knee", "hip", "head", "swing_knee", "swing_foot")


@given(postures, STANCES)
def test_point_jacobians_against_finite_differences(lopsided, q, stance):
    """The Jacobian of every named point with respect to q."""
    for name in POINTS:
        kin = lopsided.point_kinematics(name, q, stance=stance)
        num = fd(lambda z, name=name: lopsided.points(z, stance)[name], q)
        np.testing.assert_allclose(kin.jacobian, num, atol=1e-7, err_msg=name)


@pytest.fixture(scope="module")
def formulation(robot):
    """The climb's time polynomial on its default grid."""
    return TimePolynomial(robot, rp.ClimbProblem())


@given(vectors(15, -0.3, 0.3))
def test_path_row_jacobian_against_finite_differences(formulation, noise):
    """Every nonlinear path row (torque, friction, normal force, tau_v, clearance, body) at a
    random decision vector near the straight line, on a few grid points."""
    tr = formulation
    x = tr.param.straight_line() + noise[: tr.size]
    pts = np.linspace(0.05, 0.45, 5)
    rows = tr.path_rows(x, pts, jac=True)
    num = fd(lambda z: tr.path_rows(z, pts, jac=False).values, x)
    scale = np.maximum(1.0, np.abs(num).max(axis=1, keepdims=True))
    assert np.all(np.abs(rows.jacobian - num) <= 1e-5 * scale)


@given(vectors(15, -0.3, 0.3))
def test_cost_gradient_against_finite_differences(formulation, noise):
    tr = formulation
    x = tr.param.straight_line() + noise[: tr.size]
    _, g = tr.cost(x, gradient=True)
    num = fd(lambda z: np.array([tr.cost(z)]), x)[0]
    np.testing.assert_allclose(g, num, rtol=1e-5, atol=1e-4 * max(1.0, np.abs(num).max()))


# ---------------------------------------------------------------------- the order of samples
@settings(max_examples=6)  # each recomputation is a second
@given(vectors(15, -0.2, 0.2), st.randoms(use_true_random=False))
def test_the_metrics_do_not_depend_on_the_order_of_the_inner_samples(
    robot, ref, formulation, noise, rnd
):
    """Shuffling the samples between the two ends (each with its time) changes no metric but
    the trapezoids in time (the cost's, the work's and the COT made of it), whose order is
    their definition; and every metric of the motion is its independent recomputation."""
    tr = formulation
    x = tr.param.straight_line() + noise[: tr.size]
    s = tr.motion(x, np.linspace(0.0, tr.problem.duration, 41))
    t, q, dq, ddq = s.t, s.q, s.dq, s.ddq
    order = list(range(1, len(t) - 1))
    rnd.shuffle(order)
    perm = np.array([0, *order, len(t) - 1])
    a = metrics(robot, tr.problem, t, q, dq, ddq)
    b = metrics(robot, tr.problem, t[perm], q[perm], dq[perm], ddq[perm])
    assert_metrics_match(a, recompute(ref, tr.problem, t, q, dq, ddq), "in order")
    integrals = {"cost_trapezoid", "cot_mechanical"} | {k for k in a if k.startswith("work_")}
    assert {"work_positive", "work_absolute", "work_net"} <= integrals
    for key in set(a) - integrals:
        assert a[key] == b[key], key
