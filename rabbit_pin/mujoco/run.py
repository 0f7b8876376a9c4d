"""The closed loop in MuJoCo: :class:`MujocoSimulator` climbs step after step and
:func:`simulate_mujoco` returns (reports, samples, extra) in the format of
:func:`rabbit_pin.simulate.write_simulation`. Nothing is printed here."""

from __future__ import annotations

import numpy as np

from rabbit_pin.errors import InvalidArgumentError
from rabbit_pin.simulate import DEFAULT_OMEGA, Reference
from rabbit_pin.simulate.rigid import MAX_OMEGA, MAX_STAIRS

from .controller import MujocoController
from .model import MujocoBiped, require_mujoco
from .steps import MujocoStepReport, StepMonitor


class MujocoSimulator:
    """The closed loop of :class:`rabbit_pin.Simulator`, in MuJoCo."""

    def __init__(
        self,
        robot,
        sol,
        stairs: int = 10,
        omega: float = DEFAULT_OMEGA,
        torque_limit: float | None = None,
        contact: dict | None = None,
        mu: float | None = None,
    ) -> None:
        if not 0 < omega <= MAX_OMEGA:  # the rigid engine's bounds (rabbit_pin.simulate.rigid)
            raise InvalidArgumentError(f"omega={omega}; expected a bandwidth in (0, {MAX_OMEGA:g}]")
        if not 1 <= stairs <= MAX_STAIRS:
            raise InvalidArgumentError(f"stairs={stairs}; expected 1 .. {MAX_STAIRS}")
        if torque_limit is not None and not (np.isfinite(torque_limit) and torque_limit > 0):
            raise InvalidArgumentError(
                f"torque_limit={torque_limit}; expected a finite controller saturation > 0 [N m]"
            )
        self.robot, self.sol = robot, sol
        self.ref = Reference(sol)
        self.stairs = sol.problem.stairs
        self.n_stairs = int(stairs)
        if mu is not None and not (np.isfinite(mu) and mu > 0):
            raise InvalidArgumentError(f"mu={mu}; expected a finite friction coefficient > 0")
        self.mu = float(sol.problem.limits.mu if mu is None else mu)
        self.limit = float(sol.problem.limits.torque if torque_limit is None else torque_limit)
        self.omega = float(omega)
        self.mj = MujocoBiped(robot, self.stairs, self.n_stairs + 1, self.mu, self.limit, contact)
        self.controller = MujocoController(robot, self.ref, self.mj, omega, self.limit)
        self.kp, self.kd, self.B = self.controller.kp, self.controller.kd, self.controller.B

    def control(self, t: float, stance: str):
        """Joint torques (saturated, raw), the tracking error and paper q, at the current state."""
        return self.controller(t, stance)

    def step(self, k: int, stance: str, t_world: float) -> tuple[MujocoStepReport, dict]:
        """Step ``k`` on ``stance`` from world time ``t_world``, to its end: report, samples."""
        mj = require_mujoco()
        mjb, robot = self.mj, self.robot
        swing = "right" if stance == "left" else "left"
        rep = MujocoStepReport(step=k, stance=stance, start_time=t_world)
        anchor = mjb.foot(stance)
        r = mjb.contact["foot_radius"]
        mon = StepMonitor(rep, anchor, mjb.m.opt.timestep, r, self.ref.T)
        while mon.ending is None:
            mj.mj_step1(mjb.m, mjb.d)  # kinematics, M and bias at time t
            tau, raw, err, q = self.control(mon.t, stance)
            foot = mjb.foot(stance)
            mjb.d.ctrl[:] = tau
            mj.mj_step2(mjb.m, mjb.d)  # contact forces at time t, then the state at t + dt
            forces = mjb.contact_forces()
            mon.control(t_world, q, err, tau, raw, self.limit)
            mon.stance_contact(q, foot, forces[stance][0], forces[swing][1] == 0)
            mon.swing_contact(forces[swing][1], forces[swing][2])
            mon.clearance(robot, self.stairs, q, stance, k)
            mon.advance()
        qp, vp = mjb.state()
        sm = robot.stance_map(stance)
        q = sm.A_inv @ (qp[2:] - sm.angles0)
        w, h = self.stairs.tread, self.stairs.rise
        tread_mid = np.array([(k + 1) * w, (k + 1) * h])
        return mon.finish(t_world, (qp, vp), q, mjb.foot(swing), tread_mid)

    def run(self, dq_push=None):
        """Climb from the solution's start (plus ``dq_push`` on dq): reports, samples, extra."""
        mj = require_mujoco()
        robot, mjb = self.robot, self.mj
        stance = self.sol.problem.stance
        q0 = np.array(self.sol.q[0], dtype=float)
        dq0 = np.array(self.sol.dq[0], dtype=float)
        if dq_push is not None:
            dq0 = dq0 + np.asarray(dq_push, dtype=float)
        mj.mj_resetData(mjb.m, mjb.d)
        mjb.set_state(robot.configuration(q0, stance), robot.velocity(q0, dq0, stance))
        mj.mj_forward(mjb.m, mjb.d)
        reports, samples = [], []
        t_world, k = 0.0, 0
        while k < self.n_stairs:
            rep, sample = self.step(k, stance, t_world)
            reports.append(rep)
            samples.append(sample)
            if not rep.ok:
                break
            t_world += rep.duration
            stance, k = ("right" if stance == "left" else "left"), k + 1
        climbed = sum(r.touchdown for r in reports)
        extra = {
            "engine": "mujoco",
            "mujoco_version": mj.__version__,
            "contact": {**mjb.contact, "mu": self.mu},
            "omega": self.omega,
            "push": None if dq_push is None else [float(v) for v in np.ravel(dq_push)],
            "climbed": climbed,
            "clean": climbed == self.n_stairs and all(r.ok for r in reports),
        }
        return reports, samples, extra


def simulate_mujoco(
    robot,
    solution,
    stairs: int = 10,
    push=None,
    omega: float = DEFAULT_OMEGA,
    torque_limit: float | None = None,
    contact: dict | None = None,
    mu: float | None = None,
):
    """Climb ``stairs`` stairs in MuJoCo tracking ``solution``: (reports, samples, extra).
    ``torque_limit`` (the controller's saturation) and ``mu`` (the ground's friction) default
    to the solution's limits.

    ``push`` is added to the solution's initial dq: a (5,) array, or a float on dq1 alone.
    Write the result with :func:`rabbit_pin.simulate.write_simulation`;
    :func:`rabbit_pin.mujoco.step_table` is the per-step table.
    """
    if push is not None and np.ndim(push) == 0:
        push = np.array([float(push), 0.0, 0.0, 0.0, 0.0])
    sim = MujocoSimulator(robot, solution, stairs, omega, torque_limit, contact, mu)
    return sim.run(push)
