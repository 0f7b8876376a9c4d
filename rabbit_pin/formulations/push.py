"""The push margin of the exact zero dynamics (``ClimbProblem(push=...)``, ``climb
--push-margin DQ1``), a part of :class:`~.phase.PhaseFormulation`.

A push of dq1 by p at lift-off (``problem.push`` > 0) changes sigma by M[0, 0](q_start) p and,
once the controller is back on the virtual constraints, the step follows the same zero dynamics
from theta_dot+ + M[0, 0] p / I(theta+). Rows "push torque", "push friction" and "push normal"
keep the torque limit and the contact (friction cone, normal-force floor) along both pushed
motions, p = +push and -push, and "push momentum" keeps them moving forward; their Jacobians
add d theta_dot+ / dx through I. The forces are affine in zeta at a given theta, so rows at
+-push hold for every push in between.
With a free posture, q(0) moves with x, and so does M[0, 0](q(0)): its d/dx comes from the
inverse dynamics' derivatives (M[0, 0] = tau_v(q, 0, e1) - g1).
"""

from __future__ import annotations

import numpy as np

from ..limits import Rows, path_rows
from ..motion import Dynamics, Samples

#: The limits the pushed motions keep (``problem.push``): the contact, and the torques it takes.
PUSH_KINDS = ("torque", "friction", "normal")


class PushMargin:
    """The push rows of a :class:`~.phase.PhaseFormulation` (mixed into it)."""

    def pushed(self, x, sign: float, jac: bool):
        """x of the motion after a push of sign * problem.push on dq1 at lift-off (the module
        docstring), and d x_pushed / d x (or None)."""
        (q, qp, _), (jq, jqp, _) = self.geometry(x, np.array([0.0]))
        inertia, _, dI, _ = self._inertia(q, qp, jq, jqp, jac)
        push, dpush = self._push_sigma(x, jac)
        xp = np.array(x, dtype=float, copy=True)
        xp[self.rate] += sign * push / inertia[0]
        if not jac:
            return xp, None
        D = np.eye(self.size)
        D[self.rate] -= sign * push / inertia[0] ** 2 * dI[0]
        if dpush is not None:
            D[self.rate] += sign * dpush / inertia[0]
        return xp, D

    def _push_sigma(self, x, jac: bool):
        """The push's change of sigma, M[0, 0](q(0)) problem.push, and its d/dx (None when
        q(0) is fixed): M[0, 0] = tau_v(q, 0, e1) - g1 (:meth:`_inertia` with q' = e1)."""
        if self.ends is None or not self.problem.free_posture:
            return self.push_sigma, None
        q0 = self.ends.q_start(x)[None]
        e1 = np.zeros((1, 5))
        e1[0, 0] = 1.0
        jq = self.ends.E0[None]
        m00, _, dm00, _ = self._inertia(q0, e1, jq, np.zeros_like(jq), True)
        push = float(self.problem.push)
        return float(m00[0]) * push, (dm00[0] * push if jac else None)

    def push_rows(self, x, points, jac) -> list[Rows]:
        """Friction, normal-force and momentum rows along both pushed motions at ``points``."""
        out = []
        for k, sign in enumerate((1.0, -1.0)):
            xp, D = self.pushed(x, sign, jac)
            s = self.samples(xp, points, jac)
            if jac:
                s = Samples(
                    s.points, s.t, s.q, s.dq, s.ddq, s.duration, s.interior,
                    *(a @ D for a in (s.jq, s.jdq, s.jddq, s.dt_dx)), s.dT_dx @ D,
                    s.foot_offset, None if s.doffset_dx is None else s.doffset_dx @ D,
                )  # fmt: skip
            dyn = Dynamics.along(self.robot, self.problem.stance, s, jac)
            r = path_rows(self.robot, self.problem, s, dyn, PUSH_KINDS, jac)
            kind = np.char.add("push ", r.kind.astype(str))
            slot = r.slot + 30_000 + k * 100
            out.append(Rows(r.values, r.jacobian, kind, r.point, r.scale, slot))
            out.append(self._momentum_rows(xp, points, jac, D, "push momentum", 20_001 + k))
        return out
