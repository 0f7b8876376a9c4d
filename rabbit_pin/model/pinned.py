"""Single-sample dynamics of the pinned biped: the simulator's path, one state at a time.

:mod:`rabbit_pin.model.dynamics` evaluates trajectories (batches of samples) and validates its
inputs; called once per right-hand side, its fixed overhead dominates (0.1-0.2 ms for the mass
matrix and the bias, against 2-3 us for a bare ``pin.rnea``). :class:`PinnedStance` instead
builds, once per stance leg, two Pinocchio models of the same bodies *rooted at the stance
foot* (:func:`pinned_models`) whose joint coordinates are the paper's q themselves:

* ``fixed``: a revolute joint at the foot carrying the stance tibia, then the stance knee and
  hip (reversed), then the swing hip and knee, each joint frame parallel to the world at q = 0.
  Its joint angles are q and its generalized forces (tau_v, u), so ``pin.aba`` on it *is* the
  single-support forward dynamics, with no linear algebra left to Python.
* ``rooted``: the same chain behind two world-aligned prismatic joints (x, z) at the foot. With
  their accelerations zero, ``pin.rnea`` on (0, 0, q), (0, 0, dq), (0, 0, ddq) returns the
  ground's force on the foot (the prismatic joints' forces, in the world frame) followed by
  (tau_v, u): the contact inverse dynamics in one call. Its ``crba`` and ``nonLinearEffects``
  give M_q and H (the chain's block) and G, g0 (the prismatic rows), grf = G ddq + g0.

Why q is the joint vector (signs from ``PHI_TO_Q``, q1 = phi1, q2 = phi1 - phi2, q3 = phi2 -
phi3, q4 = phi3 - phi4, q5 = phi5 - phi4, phi the segment pitches): a joint turning its child by
psi about +y adds psi to the child's pitch, about -y subtracts it; so the foot and swing-knee
joints turn about +y and the other three about -y, and at the pose q = 0 (where the frames are
placed) psi = q. The bodies' inertias are the original model's, moved to those frames at that
pose. Every quantity is checked against :mod:`rabbit_pin.model.dynamics` and the tests'
independent sympy model (``tests/test_pinned.py``). No input checks: the caller passes float
arrays of 5 (and 4 torques). Timings: ``benchmarks/single_sample.py``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import LegStructureError
from .coordinates import BASE_JOINTS, other_leg

#: Axis sign (+1: +y, -1: -y) of the rooted chain's joints: foot, stance knee, stance hip,
#: swing hip, swing knee (module docstring).
CHAIN_AXES = (1.0, -1.0, -1.0, -1.0, 1.0)


def pinned_models(robot, stance: str) -> tuple[pin.Model, pin.Model]:
    """(fixed, rooted): the robot with its ``stance`` foot as the root (module docstring)."""
    m0 = robot.model
    d0 = m0.createData()
    for name in BASE_JOINTS[:2]:
        if m0.inertias[m0.getJointId(name)].mass != 0.0:
            raise LegStructureError(robot.urdf_path, f"the {name} joint carries a mass")
    st, sw = robot.legs[stance], robot.legs[other_leg(stance)]
    pin.forwardKinematics(m0, d0, robot.configuration(np.zeros(5), stance))
    pin.updateFramePlacements(m0, d0)
    ids = [m0.getJointId(n) for n in (st.knee_joint, st.hip_joint, "base_pitch")]
    ids += [m0.getJointId(n) for n in (sw.hip_joint, sw.knee_joint)]
    # the chain's joint positions: the foot, the stance knee and hip, the swing hip and knee
    pos = [d0.oMf[m0.getFrameId(st.foot_frame)].translation] + [
        d0.oMi[j].translation for j in (ids[0], ids[1], ids[3], ids[4])
    ]
    parents = (None, 0, 1, 2, 3)  # index of each joint's parent in the chain
    out = []
    for rooted in (False, True):
        m = pin.Model()
        m.gravity = m0.gravity
        parent = 0
        if rooted:
            for name, joint in (("foot_x", pin.JointModelPX()), ("foot_z", pin.JointModelPZ())):
                parent = m.addJoint(parent, joint, pin.SE3.Identity(), name)
        chain = []
        for k, (body, axis) in enumerate(zip(ids, CHAIN_AXES, strict=True)):
            up = parent if parents[k] is None else chain[parents[k]]
            origin = np.zeros(3) if parents[k] is None else pos[parents[k]]
            joint = pin.JointModelRY() if axis > 0 else _minus_y()
            jid = m.addJoint(up, joint, pin.SE3(np.eye(3), pos[k] - origin), f"q{k + 1}")
            inertia = d0.oMi[body].act(m0.inertias[body])  # in the world frame at q = 0
            m.appendBodyToJoint(jid, pin.SE3(np.eye(3), pos[k]).actInv(inertia), pin.SE3.Identity())
            chain.append(jid)
        out.append(m)
    return out[0], out[1]


def _minus_y() -> pin.JointModelRevoluteUnaligned:
    return pin.JointModelRevoluteUnaligned(np.array([0.0, -1.0, 0.0]))


class PinnedStance:
    """Single-sample dynamics with the ``stance`` foot pinned (see the module docstring)."""

    def __init__(self, robot, stance: str) -> None:
        self.fixed, self.rooted = pinned_models(robot, stance)
        self._fdata, self._rdata = self.fixed.createData(), self.rooted.createData()
        self._x, self._v, self._a = np.zeros(7), np.zeros(7), np.zeros(7)
        self._tau = np.zeros(5)

    def inverse(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray):
        """Contact inverse dynamics of one sample: (tau (5,), grf (2,)), one ``pin.rnea``."""
        self._x[2:], self._v[2:], self._a[2:] = q, dq, ddq
        t = pin.rnea(self.rooted, self._rdata, self._x, self._v, self._a)
        return t[2:], t[:2]

    def accelerations(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray, tau_v: float = 0.0):
        """Single-support ddq (5,) for torques u (4,) and tau_v, one ``pin.aba``."""
        tau = self._tau
        tau[0], tau[1:] = tau_v, u
        return pin.aba(self.fixed, self._fdata, q, dq, tau)

    def forward(self, q: np.ndarray, dq: np.ndarray, u: np.ndarray, tau_v: float = 0.0):
        """Single-support forward dynamics of one sample: (ddq (5,), grf (2,)), one ``pin.aba``
        and one ``pin.rnea``."""
        tau = self._tau
        tau[0], tau[1:] = tau_v, u
        ddq = pin.aba(self.fixed, self._fdata, q, dq, tau)
        self._x[2:], self._v[2:], self._a[2:] = q, dq, ddq
        return ddq, pin.rnea(self.rooted, self._rdata, self._x, self._v, self._a)[:2]

    def terms(self, q: np.ndarray, dq: np.ndarray):
        """(M_q (5, 5), H (5,), G (2, 5), g0 (2,)) at one paper state: one ``pin.crba`` and one
        ``pin.nonLinearEffects`` on the rooted model."""
        self._x[2:], self._v[2:] = q, dq
        M = pin.crba(self.rooted, self._rdata, self._x)
        h = pin.nonLinearEffects(self.rooted, self._rdata, self._x, self._v)
        return M[2:, 2:], h[2:], M[:2, 2:], h[:2]


__all__ = ["CHAIN_AXES", "PinnedStance", "pinned_models"]
