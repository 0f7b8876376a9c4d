"""The energy costs of a formulation (``ClimbProblem.cost`` "work", "electrical" or "cot"): by
the formulation's own quadrature (:meth:`~.base.Formulation.quadrature`), with their analytic
gradient and a positive semi-definite Hessian approximation for the solvers.

The integrands and their smoothing are :mod:`rabbit_pin.energy`'s. The gradient follows the
chain rule through the contact inverse dynamics (d tau / d x), the joint rates (d dq / d x),
the quadrature weights (d w / d x, when the duration or the phase's span moves with x) and,
for "cot", the hip's advance d(x) = |hip(q(T)) - hip(q(0))|. The Hessian approximation is the
torque cost's Gauss-Newton matrix scaled by the ratio of the two costs at x, (C / J) 2 sum_j
w_j (du_j/dx)^T (du_j/dx): the curvature of the smoothed kinks is left out (it grows as
1 / eps), and the solvers update the rest (damped BFGS) from there.
"""

from __future__ import annotations

import numpy as np

from ..energy import GRAVITY, Joints, MotorArrays, integrand, require_motors, units
from ..motion import Dynamics


class EnergyCost:
    """The energy cost of one formulation (built by :class:`~.base.Formulation`)."""

    def __init__(self, form) -> None:
        p, robot = form.problem, form.robot
        require_motors(robot, p.cost)
        self.form, self.kind = form, p.cost
        self.joints = Joints.of(robot, p.stance)
        power, rate = units(robot, p.stance)
        #: the smoothing of |p| and max(P, 0) [W], and of sign(omega) [rad/s]
        self.eps, self.delta = p.cost_smoothing * power, p.cost_smoothing * rate
        self.motors = MotorArrays.of(robot, self.joints) if p.cost == "electrical" else None
        self.weight = robot.total_mass * GRAVITY
        self._last: tuple | None = None  # x, value, gradient, Hessian approximation
        self._value: tuple | None = None  # x, value

    def clear(self) -> None:
        self._last = self._value = None

    def cost(self, x: np.ndarray, gradient: bool = False):
        """The cost at x [J, or dimensionless for "cot"], and its gradient if asked."""
        hit = self._last
        if hit is not None and np.array_equal(hit[0], x):
            return (hit[1], hit[2]) if gradient else hit[1]
        if not gradient:
            if self._value is None or not np.array_equal(self._value[0], x):
                self._value = (np.array(x, dtype=float, copy=True), self._evaluate(x, False)[0])
            return self._value[1]
        value, g, H = self._evaluate(x, True)
        self._last = (np.array(x, dtype=float, copy=True), value, g, H)
        return value, g

    def gauss_newton(self, x: np.ndarray) -> np.ndarray:
        """The PSD Hessian approximation at x (the module docstring)."""
        self.cost(x, gradient=True)
        return self._last[3]

    def _evaluate(self, x: np.ndarray, jac: bool):
        form = self.form
        s, w, dw = form.quadrature(x, jac)
        dyn = Dynamics.along(form.robot, form.problem.stance, s, jac)
        torque, rate = self.joints.motion(dyn.idd.tau, s.dq)
        f, f_t, f_r = integrand(self.kind, torque, rate, self.eps, self.delta, self.motors)
        per_node = f.sum(axis=1)
        value = float(w @ per_node)
        if not jac:
            if self.kind == "cot":
                value /= self.weight * self._distance(x, False)[0]
            return value, None, None
        dtorque = np.einsum("nkx,kj->njx", dyn.dtau_dx, self.joints.torque_map)
        drate = np.einsum("nkx,kj->njx", s.jdq, self.joints.rate_map)
        g = np.einsum("n,nj,njx->x", w, f_t, dtorque) + np.einsum("n,nj,njx->x", w, f_r, drate)
        if dw is not None:
            g = g + per_node @ dw
        if self.kind == "cot":
            d, dd = self._distance(x, True)
            g = g / (self.weight * d) - value / (self.weight * d * d) * dd
            value /= self.weight * d
        u, du = dyn.idd.u, dyn.dtau_dx[:, 1:]
        J = float(np.einsum("j,ji->", w, u**2))
        H = 2.0 * np.einsum("j,jiz,jiy->zy", w, du, du)
        return value, g, H * (abs(value) / max(J, 1e-300))

    def _distance(self, x: np.ndarray, jac: bool):
        """The hip's advance d(x) [m] and d d / d x (None without ``jac``)."""
        form = self.form
        ends = form.samples(x, np.array([0.0, form.end]), jac=jac)
        (hip,) = form.robot.points_kinematics(("hip",), ends.q, form.problem.stance)
        adv = hip.position[1] - hip.position[0]
        d = float(np.hypot(*adv))
        if not jac:
            return d, None
        dadv = hip.jacobian[1] @ ends.jq[1] - hip.jacobian[0] @ ends.jq[0]
        return d, (adv / d) @ dadv
