"""The controller of :class:`rabbit_pin.simulate.Simulator`, built from MuJoCo's quantities.

Input-output linearization of the saved reference (:class:`rabbit_pin.simulate.Reference`)
with PD gains omega^2, 2 omega, the stance foot pinned in the controller's model by its
Jacobian (``mj_jac``) and derivative (``mj_jacDot``), with ``mj_fullM`` and ``qfrc_bias``:

    M a + c = B tau + J^T lambda,   J a + Jdot v = 0,   y'' = L A^-1 a_theta + extra = v_cmd

solved for the four joint torques, then clipped at the torque limit.
"""

from __future__ import annotations

import numpy as np


class MujocoController:
    """Joint torques tracking ``ref`` on the MuJoCo model ``mjb`` (a :class:`MujocoBiped`)."""

    def __init__(self, robot, ref, mjb, omega: float, limit: float) -> None:
        self.robot, self.ref, self.mj = robot, ref, mjb
        self.limit = float(limit)
        self.kp, self.kd = omega**2, 2.0 * omega
        nv = robot.model.nv
        self.B = np.zeros((nv, len(mjb.actuated)))
        self.B[mjb.actuated, np.arange(len(mjb.actuated))] = 1.0

    def __call__(self, t: float, stance: str):
        """(saturated torques, raw torques, max |y|, paper q) at the current state, time ``t``
        into the step on ``stance``."""
        mjb, robot = self.mj, self.robot
        sm = robot.stance_map(stance)
        qp, vp = mjb.state()
        q = sm.A_inv @ (qp[2:] - sm.angles0)
        dq = sm.A_inv @ vp[2:]
        y, dy, L, extra = self.ref.outputs(t, q, dq)
        M, c = mjb.mass_matrix(), mjb.bias()
        J, jdv = mjb.foot_jacobian(stance)
        nv = len(c)
        K = np.zeros((nv + 2, nv + 2))
        K[:nv, :nv], K[:nv, nv:], K[nv:, :nv] = M, -J.T, J
        rhs = np.zeros((nv + 2, 1 + self.B.shape[1]))
        rhs[:nv, 0], rhs[nv:, 0] = -c, -jdv
        rhs[:nv, 1:] = self.B
        sol = np.linalg.solve(K, rhs)
        P = L @ sm.A_inv
        a0, G = sol[2:nv, 0], sol[2:nv, 1:]
        v_cmd = -self.kp * y - self.kd * dy
        tau = np.linalg.solve(P @ G, v_cmd - extra - P @ a0)
        return np.clip(tau, -self.limit, self.limit), tau, float(np.abs(y).max()), q
