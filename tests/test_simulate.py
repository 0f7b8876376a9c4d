"""Closed-loop hybrid simulation (``rabbit_pin.simulate``): energy, touch-down events, the
paper's step and the exact periodic gait in closed loop."""

from __future__ import annotations

import json

import numpy as np
import pytest
from reference_model import reference_biped
from scipy.integrate import solve_ivp

import rabbit_pin as rp
from rabbit_pin.cli import main
from rabbit_pin.simulate import ARM_FRACTION


def test_zero_torque_single_support_conserves_energy(robot, paper):
    """No torque, no impact: KE + PE of the independent sympy model stays constant."""
    sim = rp.Simulator(robot, paper)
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
    sim = rp.Simulator(robot, paper)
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


@pytest.mark.slow
@pytest.mark.xdist_group("exact")
def test_closed_loop_climb_of_ten_stairs_recovers_from_a_push(robot, exact, tmp_path, capsys):
    """Input-output linearization of the virtual constraints, torques saturated: 10 stairs
    with no slip, no scuff, valid impacts, from a pushed start back to the planned step; the
    return map's eigenvalues inside the unit circle."""
    _, sol = exact
    sol.save(tmp_path)
    assert main(["simulate", str(tmp_path), "--stairs", "10", "--perturb", "0.1"]) == 0
    out = capsys.readouterr().out
    assert "stable (all |eigenvalues| < 1)" in out
    data = json.loads((tmp_path / "simulation.json").read_text())
    steps = data["steps"]
    assert len(steps) == 10 and all(s["ok"] for s in steps)
    assert all(s["max_torque"] <= 150.0 + 1e-9 for s in steps)
    assert steps[0]["touchdown_time"] < 0.49  # the push shortens the first step ...
    assert abs(steps[-1]["touchdown_time"] - 0.5) < 1e-3  # ... and the gait returns to T
    assert data["poincare"]["max_abs_eigenvalue"] < 1.0


class _LinearReturnMap:
    """A stand-in for a Simulator whose return map is x -> x* + A (x - x*): the real
    ``Simulator.poincare`` (central differences of ``return_map``) then finds A."""

    poincare = rp.Simulator.poincare

    def __init__(self, A: np.ndarray, x_star: np.ndarray) -> None:
        self.A, self.x_star = A, x_star

    def return_map(self, x, stance):
        return self.x_star + self.A @ (x - self.x_star)


def _rotation_block(modulus: float, angle: float, rest: float) -> np.ndarray:
    """10 x 10: a 2 x 2 block with eigenvalues modulus * exp(+-i angle), the rest diagonal."""
    A = np.diag(np.full(10, rest))
    c, s = modulus * np.cos(angle), modulus * np.sin(angle)
    A[:2, :2] = [[c, -s], [s, c]]
    return A


@pytest.mark.parametrize(
    ("modulus", "angle", "stable"),
    [
        (1.2, 1.2, False),  # |lambda| = 1.2 > 1 but Re lambda = 0.43 < 1: unstable
        (0.9, 2.5, True),  # |Re lambda| = 0.72, |lambda| = 0.9
        (1.05, np.pi, False),  # real and negative: -1.05
    ],
)
def test_stability_judges_the_eigenvalue_magnitude(robot, modulus, angle, stable):
    rng = np.random.default_rng(5)
    x_star = rng.normal(size=10)
    A = _rotation_block(modulus, angle, 0.3)
    states = [(x_star[:5] + 0.1, x_star[5:]), (x_star[:5], x_star[5:])]
    st = rp.simulate.stability(_LinearReturnMap(A, x_star), states, "left")
    assert st["max_abs_eigenvalue"] == pytest.approx(modulus, rel=1e-6)
    assert st["stable"] is stable
    assert st["fixed_point_residual"] == pytest.approx(0.0, abs=1e-12)
    eig = np.array([complex(*e) for e in st["eigenvalues"]])
    expected = np.linalg.eigvals(A)
    key = np.lexsort  # sort both by (real, imag)
    np.testing.assert_allclose(
        eig[key((eig.imag, eig.real))], expected[key((expected.imag, expected.real))], atol=1e-6
    )
    # the fixed-point residual is |P(x) - x| at the last state
    off = [(x_star[:5], x_star[5:] + 0.01)]
    res = rp.simulate.stability(_LinearReturnMap(A, x_star), off, "left")
    expected_res = np.abs(
        A @ np.r_[np.zeros(5), np.full(5, 0.01)] - np.r_[np.zeros(5), np.full(5, 0.01)]
    )
    assert res["fixed_point_residual"] == pytest.approx(expected_res.max(), rel=1e-9)


class _Checked(_LinearReturnMap):
    """Asserts the stance it is asked about; no touch-down from the fixed point itself."""

    def return_map(self, x, stance):
        assert stance == "right"
        if np.array_equal(x, self.x_star):
            return None
        return super().return_map(x, stance)


def test_stability_asks_about_the_given_stance_and_reports_a_missing_return(robot):
    x_star = np.linspace(-1.0, 1.0, 10)
    sim = _Checked(_rotation_block(0.5, 1.0, 0.2), x_star)
    st = rp.simulate.stability(sim, [(x_star[:5], x_star[5:])], "right")
    assert st["fixed_point_residual"] is None  # the state itself did not return
    assert st["max_abs_eigenvalue"] == pytest.approx(0.5, rel=1e-6) and st["stable"] is True


class _Eigenvalues:
    def __init__(self, eig):
        self.eig = np.asarray(eig)

    def return_map(self, x, stance):
        return x

    def poincare(self, x, stance):
        return np.diag(self.eig), self.eig


def test_an_eigenvalue_on_the_unit_circle_is_not_stable():
    x = (np.zeros(5), np.zeros(5))
    st = rp.simulate.stability(_Eigenvalues([1.0, 0.5, 0.1j]), [x], "left")
    assert st["max_abs_eigenvalue"] == 1.0 and st["stable"] is False
    st = rp.simulate.stability(_Eigenvalues([0.6 + 0.8j, 0.6 - 0.8j]), [x], "left")
    assert st["max_abs_eigenvalue"] == pytest.approx(1.0, abs=1e-15)
    assert st["stable"] is (st["max_abs_eigenvalue"] < 1.0)


def test_a_step_is_the_closed_loop_solution_to_its_tolerance(robot, paper):
    """The step's samples against an independent, much tighter integration (DOP853 at 1e-12)
    of the same closed loop from the same state, up to the touch-down it found: they agree to
    well within the simulator's own tolerance (1e-8 relative and absolute). A step taken
    without an index is step 0."""
    sim = rp.Simulator(robot, paper)
    ts, xs, rep, _ = sim.step(paper.q[0], paper.dq[0], "left")
    assert rep.step == 0 and rep.stance == "left" and rep.touchdown
    x0 = np.concatenate((paper.q[0], paper.dq[0]))
    fine = solve_ivp(lambda t, x: sim.rhs(t, x, "left"), (0.0, ts[-1]), x0, method="DOP853",
                     rtol=1e-12, atol=1e-12, t_eval=ts)  # fmt: skip
    assert fine.success
    assert np.abs(fine.y.T - xs).max() < 1e-6


class _CubicReturnMap(_LinearReturnMap):
    """x -> x* + A (x - x*) + (x - x*)**3 (elementwise), None for a push of more than
    ``reach`` to the ``side`` of x* (+1 or -1) in some coordinate: its linearization at x*
    is A, and a perturbation beyond reach does not touch down."""

    def __init__(self, A, x_star, reach=np.inf, side=1.0):
        super().__init__(A, x_star)
        self.reach, self.side = reach, side

    def return_map(self, x, stance):
        d = x - self.x_star
        if np.max(self.side * d) > self.reach:
            return None
        return super().return_map(x, stance) + d**3


def test_the_poincare_map_is_the_local_linearization_of_the_return_map():
    """Central differences of the return map about x* (10 columns, a small step): a cubic
    term of the map does not enter them, and a perturbed step that does not return (on
    either side) is an error, not a column."""
    x_star = np.linspace(-0.5, 0.5, 10)
    A = _rotation_block(0.8, 0.7, 0.4) + 0.05 * np.arange(100).reshape(10, 10) / 100
    J, eig = rp.Simulator.poincare(_CubicReturnMap(A, x_star), x_star, "left")
    np.testing.assert_allclose(J, A, rtol=0, atol=1e-8)
    np.testing.assert_allclose(np.sort_complex(eig), np.sort_complex(np.linalg.eigvals(A)),
                               atol=1e-7)  # fmt: skip
    J, _ = rp.Simulator.poincare(_CubicReturnMap(A, x_star, reach=0.5), x_star, "left", eps=0.1)
    np.testing.assert_allclose(J, A + 0.01 * np.eye(10), atol=1e-12)  # (eps**3 + eps**3) / 2 eps
    for side in (1.0, -1.0):
        sim = _CubicReturnMap(A, x_star, reach=1e-6, side=side)
        with pytest.raises(rp.errors.InvalidArgumentError,
                           match="^a perturbed step did not touch down$"):  # fmt: skip
            rp.Simulator.poincare(sim, x_star, "left")


def test_a_run_stops_at_an_inadmissible_impact(robot, paper):
    """The paper's step touches down with an impulse outside the friction cone: a run (of
    ten stairs unless told, as the CLI's) stops after it, with no state beyond the start."""
    calls = []
    reports, samples, states = rp.Simulator(robot, paper).run(progress=lambda *a: calls.append(a))
    assert [r.ending for r in reports] == ["bad-impact"] and reports[0].touchdown
    assert len(samples) == 1 and len(states) == 1 and calls == [(1, 10)]
