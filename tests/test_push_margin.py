"""The push margin of the exact zero dynamics (ClimbProblem.push, climb --push-margin): the
pushed motions, their rows and Jacobians, and the problem field."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.errors import InvalidArgumentError
from rabbit_pin.formulations import PhaseFormulation
from rabbit_pin.limits import Rows
from rabbit_pin.model.dynamics import mass_matrix
from rabbit_pin.problem import ClimbProblem

PUSH = 0.3


@pytest.fixture(scope="module")
def form(robot):
    p = rp.stair_problem(robot, hip_back=0.4, degree=6, zero_dynamics="exact", push=PUSH)
    return PhaseFormulation(robot, p)


def _x(form, rate=2.0):
    s = np.arange(1, form.degree) / form.degree
    inner = form.qa_start[:, None] + (form.qa_end - form.qa_start)[:, None] * s
    inner[3] += 0.6 * np.sin(np.pi * s)  # swing knee bent
    return np.concatenate((inner.ravel(), [rate]))


def test_a_push_changes_the_momentum_about_the_foot_by_m11_times_the_push(form, robot):
    """sigma = (M dq)[0] at lift-off, from the batch mass matrix: the pushed motion starts with
    the nominal dq plus the push on dq1, projected on the virtual constraints' momentum."""
    x = _x(form)
    q0 = np.array(form.problem.q_start)
    M = mass_matrix(robot, q0[None], "left")[0]
    dq0 = form.samples(x, np.array([0.0])).dq[0]
    for sign in (1.0, -1.0):
        xp, _ = form.pushed(x, sign, False)
        dqp = form.samples(xp, np.array([0.0])).dq[0]
        pushed = dq0 + np.array([sign * PUSH, 0, 0, 0, 0])
        assert abs((M @ dqp)[0] - (M @ pushed)[0]) <= 1e-10 * abs((M @ pushed)[0])
        assert np.allclose(dqp[1:] / (dqp @ form.c), dq0[1:] / (dq0 @ form.c))  # same h'(theta)


def test_push_rows_jacobian_against_finite_differences(form):
    x = _x(form)
    pts = np.linspace(0.0, 1.0, 9)

    def values(y):
        return Rows.concatenate(form.push_rows(y, pts, False)).values

    rows = Rows.concatenate(form.push_rows(x, pts, True))
    assert set(rows.kind) == {"push torque", "push friction", "push normal", "push momentum"}
    assert np.abs(rows.values - values(x)).max() <= 1e-12
    h = 1e-6
    num = np.column_stack(
        [(values(x + h * e) - values(x - h * e)) / (2 * h) for e in np.eye(len(x))]
    )
    scale = np.maximum(1.0, np.abs(num).max(axis=1, keepdims=True))
    assert (np.abs(num - rows.jacobian) / scale).max() < 1e-6
    # the push rows are among the formulation's path rows, each with its own slot
    every = form.path_rows(x, pts, jac=False)
    assert (np.char.startswith(every.kind.astype(str), "push")).sum() == len(rows.values)
    keys = set(zip(every.point.tolist(), every.slot.tolist(), strict=True))
    assert len(keys) == len(every.values)


def test_the_contact_forces_are_affine_in_zeta_at_a_given_phase(form, robot):
    """Why rows at +-push cover every push in between: at fixed theta the forces of the zero
    dynamics are affine in zeta = sigma^2 / 2 (three lift-off rates, one line)."""
    x = _x(form)
    pts = np.linspace(0.0, 1.0, 7)
    zetas, forces = [], []
    for rate in (1.5, 2.0, 2.6):
        y = x.copy()
        y[-1] = rate
        s = form.samples(y, pts)
        zetas.append(form.zero_dynamics(y)["zeta0"])
        forces.append(robot.inverse_dynamics(s.q, s.dq, s.ddq, "left").grf)
    z, f = np.array(zetas), np.array(forces)
    mid = f[0] + (f[2] - f[0]) * (z[1] - z[0]) / (z[2] - z[0])
    assert np.abs(mid - f[1]).max() <= 1e-8 * np.abs(f).max()


def test_the_push_field_is_checked_and_saved_only_when_set():
    with pytest.raises(InvalidArgumentError, match="push=-0.1"):
        ClimbProblem(zero_dynamics="exact", push=-0.1)
    with pytest.raises(InvalidArgumentError, match="exact zero dynamics"):
        ClimbProblem(push=0.3)
    with pytest.raises(InvalidArgumentError, match="push"):
        ClimbProblem(zero_dynamics="exact", push=float("nan"))
    assert "push" not in ClimbProblem().to_dict()
    p = ClimbProblem(zero_dynamics="exact", push=0.3)
    assert p.to_dict()["push"] == 0.3 and ClimbProblem.from_dict(p.to_dict()) == p
    assert ClimbProblem.from_dict(ClimbProblem().to_dict()).push == 0.0


def test_no_push_no_push_rows(robot):
    p = rp.stair_problem(robot, hip_back=0.4, degree=6, zero_dynamics="exact")
    f = PhaseFormulation(robot, p)
    kinds = set(f.path_rows(_x(f), np.linspace(0, 1, 5), jac=False).kind.astype(str))
    assert not any(k.startswith("push") for k in kinds)
