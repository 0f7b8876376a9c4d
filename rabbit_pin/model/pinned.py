"""Single-sample dynamics of the pinned biped: the simulator's path, one state at a time.

:mod:`rabbit_pin.model.dynamics` evaluates trajectories (batches of samples) and validates its
inputs; called once per right-hand side, its fixed overhead dominates (0.1-0.2 ms for the mass
matrix and the bias, against 2-3 us for a bare ``pin.rnea``). :class:`PinnedStance` instead
builds, once per stance leg, two Pinocchio models of the same bodies *rooted at the stance
foot* (:func:`pinned_models`) whose joint coordinates are the paper's q themselves:

* ``fixed``: a revolute joint at the foot carrying the stance tibia, then the stance knee and
  hip (reversed), then the swing hip and knee, each joint frame at q = 0 parallel to the world
  or (a joint about -y) turned half a turn about x.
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
placed) psi = q. Every joint is Pinocchio's RY (about its own +y; cheaper than a revolute joint
about any axis): a -y joint's frame is the world's turned by pi about x, whose +y is the
world's -y. The bodies' inertias are the original model's, moved to those frames at that
pose. Every quantity is checked against the robot's own floating-base model and the tests'
independent sympy model (``tests/test_pinned.py``). No input checks: the caller passes float
arrays of 5 (and 4 torques). Timings: ``benchmarks/single_sample.py``.

:class:`RootedBatch` evaluates the rooted model over many samples (the trajectories of
:mod:`rabbit_pin.model.dynamics`) with nothing but the Pinocchio call in the per-sample loop.
"""

from __future__ import annotations

import functools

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
    # each joint frame at q = 0, in the world: at its position, its +y along the joint's axis
    frames = [
        pin.SE3(np.eye(3) if axis > 0 else _HALF_TURN_X, p)
        for p, axis in zip(pos, CHAIN_AXES, strict=True)
    ]
    out = []
    for rooted in (False, True):
        m = pin.Model()
        m.gravity = m0.gravity
        parent = 0
        if rooted:
            for name, joint in (("foot_x", pin.JointModelPX()), ("foot_z", pin.JointModelPZ())):
                parent = m.addJoint(parent, joint, pin.SE3.Identity(), name)
        chain = []
        for k, body in enumerate(ids):
            up = parent if parents[k] is None else chain[parents[k]]
            above = pin.SE3.Identity() if parents[k] is None else frames[parents[k]]
            jid = m.addJoint(up, pin.JointModelRY(), above.actInv(frames[k]), f"q{k + 1}")
            inertia = d0.oMi[body].act(m0.inertias[body])  # in the world frame at q = 0
            m.appendBodyToJoint(jid, frames[k].actInv(inertia), pin.SE3.Identity())
            chain.append(jid)
        out.append(m)
    return out[0], out[1]


#: A half turn about x: y -> -y, z -> -z.
_HALF_TURN_X = np.diag([1.0, -1.0, -1.0])


class RootedBatch:
    """The rooted model over a batch of samples: one Pinocchio call per sample and nothing else
    in the loop but copies into preallocated arrays.

    The inputs (0, 0, q), (0, 0, dq), (0, 0, ddq) are rows of preallocated (n, 7) arrays and
    the outputs are copied from Pinocchio's Data (whose members are numpy views of its memory)
    into preallocated rows, through views made once; the buffers grow to the largest batch
    seen. One Data serves every sample: one per sample was slower (their memory does not stay
    in the cache). Not thread-safe (like a shared ``pin.Data``).
    """

    def __init__(self, rooted: pin.Model) -> None:
        self.model = rooted
        self.data = rooted.createData()
        self._size = -1
        self._slots(0)  # empty buffers (an empty batch is a batch)
        self._whole_mass = _fills_whole_mass_matrix(rooted)

    def _slots(self, n: int) -> None:
        if n <= self._size:
            return
        size, nv = max(n, 2 * self._size), self.model.nv
        self._x, self._v, self._a = np.zeros((size, nv)), np.zeros((size, nv)), np.zeros((size, nv))
        self._t = np.empty((size, nv))
        # (sample, row, variable (x, v, a), column): a sample's three matrices side by side
        self._d = np.empty((size, nv, 3, nv))
        rows = zip(self._x, self._v, self._a, strict=True)
        self._args = [(self.model, self.data, x, v, a) for x, v, a in rows]
        self._outs = [(d[:, 0], d[:, 1], d[:, 2], t) for d, t in zip(self._d, self._t, strict=True)]
        self._size = size

    def _load(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> int:
        n = len(q)
        self._slots(n)
        self._x[:n, 2:], self._v[:n, 2:], self._a[:n, 2:] = q, dq, ddq
        return n

    def rnea(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """(grf, tau) = (F_x, F_z, tau_v, u) at samples q, dq, ddq (n, 5): (n, 7), one
        ``pin.rnea`` each."""
        n = self._load(q, dq, ddq)
        rnea, t = pin.rnea, self._t
        for i, args in enumerate(self._args[:n]):
            t[i] = rnea(*args)
        return t[:n].copy()

    def derivatives(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray):
        """(t (n, 7), d (n, 7, 15)): t as :meth:`rnea`, d its derivatives with respect to q, dq
        and ddq side by side (columns 0:5, 5:10, 10:15: the columns 2: of the rooted model's
        d/dx, d/dv and mass matrix), one ``pin.computeRNEADerivatives`` each. Before
        Pinocchio 4.1 the mass matrix came as its upper triangle: the lower one is mirrored
        from it then."""
        n = self._load(q, dq, ddq)
        derivatives, tau = pin.computeRNEADerivatives, self.data.tau
        for args, (d_dx, d_dv, d_da, t) in zip(self._args[:n], self._outs[:n], strict=True):
            d_dx[...], d_dv[...], d_da[...] = derivatives(*args)
            t[...] = tau
        d, nv = self._d[:n], self.model.nv
        if not self._whole_mass:
            M = d[:, :, 2]
            M[...] = np.where(_upper(nv), M, np.swapaxes(M, 1, 2))
        return self._t[:n].copy(), d[..., 2:].reshape(n, nv, 3 * (nv - 2))  # (a copy)


def _fills_whole_mass_matrix(model: pin.Model) -> bool:
    """Whether ``computeRNEADerivatives`` fills the whole mass matrix (Pinocchio >= 4.1) or
    only its upper triangle, tried once at a generic state."""
    data = model.createData()
    x = np.linspace(0.1, 0.7, model.nq)
    M = pin.computeRNEADerivatives(model, data, x, x, x)[2]
    return bool(np.allclose(M, M.T, rtol=0.0, atol=1e-12 * np.abs(M).max()))


@functools.cache
def _upper(nv: int) -> np.ndarray:
    """The (nv, nv) mask of the upper triangle, diagonal included (built once per nv)."""
    return np.triu(np.ones((nv, nv), dtype=bool))


class PinnedStance:
    """Single-sample dynamics with the ``stance`` foot pinned (see the module docstring).

    Attributes
    ----------
    fixed, rooted : pinocchio.Model
        The models of :func:`pinned_models`.
    batch : RootedBatch
        The rooted model over many samples.
    """

    def __init__(self, robot, stance: str) -> None:
        self.fixed, self.rooted = pinned_models(robot, stance)
        self._fdata, self._rdata = self.fixed.createData(), self.rooted.createData()
        self._x, self._v, self._a = np.zeros(7), np.zeros(7), np.zeros(7)
        self._tau = np.zeros(5)
        self.batch = RootedBatch(self.rooted)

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


__all__ = ["CHAIN_AXES", "PinnedStance", "RootedBatch", "pinned_models"]
