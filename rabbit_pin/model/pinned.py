"""Single-sample dynamics of the pinned biped: the simulator's path, one state at a time.

:mod:`rabbit_pin.model.dynamics` evaluates trajectories (batches of samples) and validates its
inputs; called once per right-hand side, its fixed overhead dominates (0.1-0.2 ms for the mass
matrix and the bias, against about 1 us for a bare ``pin.rnea``). :class:`PinnedStance`
precomputes what does not change for one stance leg (the map angles = A q + angles0, the stance
foot's planar terms) and evaluates, for one paper state (q, dq), with one ``pin.crba`` and one
``pin.rnea``:

    M_q = J_phi^T M J_phi,   H = J_phi^T rnea(x, v, a0),   grf(ddq) = G ddq + g0

with J_phi = [-J_f A; A] (the pinned foot's base/paper Jacobian), v = J_phi dq, and a0 = (-dJ_f
dtheta, 0) the base acceleration that keeps the foot still at ddq = 0. So the pinned robot's
dynamics are M_q ddq + H = (tau_v, u) and the ground's force on the foot is G ddq + g0, the same
quantities as :func:`rabbit_pin.model.dynamics.mass_matrix` and :func:`~rabbit_pin.model.dynamics.
inverse_dynamics` (tested to 1e-12). No input checks: the caller passes float arrays of 5.
:meth:`PinnedStance.inverse` (tau and grf for a given ddq, one ``rnea``) takes about 10 x a
bare ``pin.rnea`` (``benchmarks/single_sample.py``); nearly all of it is numpy's per-call cost.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


class PinnedStance:
    """Single-sample dynamics with the ``stance`` foot pinned (see the module docstring)."""

    def __init__(self, robot, stance: str) -> None:
        m = robot.stance_map(stance)
        pp = robot.planar_points
        f = pp.index(m.point_names["stance_foot"])
        keep = pp.incidence[f] > 0
        self.A, self.angles0 = m.A, m.angles0
        c = pp.angle_rows[keep]  # (k, n): term k turns by c_k . theta
        cA = c @ self.A  # (k, 5)
        self.n = len(self.angles0)
        # one product gives theta and the terms' angles twice, the second time minus pi/2, so
        # one cosine gives cos and sin: y = Q q + y0 = (theta, a, a - pi/2)
        ck = c @ self.angles0
        self.Q = np.vstack((self.A, cA, cA))
        self.y0 = np.concatenate((self.angles0, ck, ck - np.pi / 2))
        # rotated terms r_k = R0_k cos a_k + R1_k sin a_k = sum over (cos, sin) of Rcs * cs
        rx, rz = pp.r0[keep, 0], pp.r0[keep, 1]
        self.Rcs = np.hstack((np.vstack((rx, rz)), np.vstack((rz, -rx))))  # (2, 2k)
        negP = np.array([[0.0, -1.0], [1.0, 0.0]])  # -P, P (x, z) = (z, -x)
        self.NRcs = negP @ self.Rcs
        self.SC = np.vstack((cA, cA))  # (2k, 5): each term's rate c_k A dq, twice
        self.model, self.data = robot.model, robot.model.createData()
        nv = robot.model.nv
        self.x = np.zeros(nv)
        self.v = np.zeros(nv)
        self.a = np.zeros(nv)
        self.jphi = np.zeros((nv, 5))
        self.jphi[2:] = self.A

    def inverse(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray):
        """Contact inverse dynamics of one sample: (tau (5,), grf (2,)), one ``pin.rnea``."""
        a0 = self._kinematics(q, dq)
        a = self.jphi @ ddq
        a[:2] += a0
        tau = pin.rnea(self.model, self.data, self.x, self.v, a)
        return tau @ self.jphi, tau[:2]

    def forward(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray, tau_v: float = 0.0):
        """Single-support forward dynamics of one sample: (ddq (5,), grf (2,))."""
        M, H, G, g0 = self.terms(q, dq)
        rhs = -H
        rhs[0] += tau_v
        rhs[1:] += u
        ddq = np.linalg.solve(M, rhs)
        return ddq, G @ ddq + g0

    def terms(self, q: np.ndarray, dq: np.ndarray):
        """(M_q (5, 5), H (5,), G (2, 5), g0 (2,)) at one paper state."""
        self.a[:2] = self._kinematics(q, dq)
        jphi = self.jphi
        M = pin.crba(self.model, self.data, self.x)
        h = pin.rnea(self.model, self.data, self.x, self.v, self.a)
        MJ = M @ jphi
        return jphi.T @ MJ, h @ jphi, MJ[:2], h[:2]

    def _kinematics(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Fill x, v and J_phi for (q, dq); return a0's base part, -dJ_f dtheta."""
        n, jphi = self.n, self.jphi
        y = self.Q @ q + self.y0
        cs = np.cos(y[n:])  # (cos a_k, sin a_k)
        # -J_f A = -P sum_k r_k c_k A, J_f = sum_k P r_k c_k^T
        jphi[:2] = (self.NRcs * cs) @ self.SC
        self.x[2:] = y[:n]
        self.v[:] = jphi @ dq
        # -dJ_f dtheta = sum_k r_k w_k^2, w_k = c_k A dq
        return (self.Rcs * cs) @ (self.SC @ dq) ** 2


__all__ = ["PinnedStance"]
