"""A planar point-foot biped from a URDF: the Pinocchio model and the paper's coordinates.

The Pinocchio model has a planar floating base made of three separate joints, ``base_x`` (PX),
``base_z`` (PZ) and ``base_pitch`` (RY), with the URDF's root link (the torso) appended on the
last one. (In pin 4.1 a ``JointModelComposite`` of the same three gives correct RNEA but wrong
analytic derivatives.) Its configuration is therefore

    q_pin = (x, z, pitch, joint angles...)    and    v_pin = dq_pin/dt,  nq = nv = 3 + n_joints

The paper's coordinates q = (q1..q5) are relative angles measured from the stance foot (see
CONVENTIONS.md). For a given stance leg the map between the pitch and joint angles
theta = q_pin[2:] and q is affine, theta = A q + theta0, and the base position follows from
pinning the stance foot at a given point.
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from .errors import InvalidArgumentError, JointAxisError, LegStructureError, URDFSyntaxError
from .kinematics import PlanarPoints
from .urdf import JointLimits, URDFTree, lock_joints, mesh_package_dirs, read_urdf

if TYPE_CHECKING:
    from .dynamics import ForwardDynamics, Impact, InverseDynamics

STANCES = ("left", "right")
BASE_JOINTS = ("base_x", "base_z", "base_pitch")
#: Paper segment names, in the order of phi = (phi1..phi5).
SEGMENTS = ("stance_tibia", "stance_femur", "torso", "swing_femur", "swing_tibia")
#: q = L @ phi: q1 = phi1, q2 = phi1 - phi2, q3 = phi2 - phi3, q4 = phi3 - phi4, q5 = phi5 - phi4
PHI_TO_Q = np.array(
    [
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, -1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, -1.0, 0.0],
        [0.0, 0.0, 0.0, -1.0, 1.0],
    ]
)
#: Names accepted by :meth:`Biped.points` and :meth:`Biped.point_kinematics`.
PAPER_POINTS = (
    "stance_foot",
    "stance_knee",
    "stance_hip",
    "hip",
    "head",
    "swing_hip",
    "swing_knee",
    "swing_foot",
)


def rabbit_urdf_path() -> Path:
    """The RABBIT URDF shipped with the package (or, in a source checkout, ``models/``)."""
    packaged = importlib.resources.files("rabbit_pin") / "models" / "rabbit.urdf"
    if packaged.is_file():
        return Path(str(packaged))
    return Path(__file__).resolve().parent.parent / "models" / "rabbit.urdf"


@dataclass(frozen=True)
class Leg:
    """One leg of the biped, as found in the model.

    Attributes
    ----------
    name : str
        ``"left"`` or ``"right"``.
    hip_joint, knee_joint, foot_frame : str
        Names in the URDF / Pinocchio model.
    hip_index, knee_index : int
        Their index in Pinocchio's velocity vector (equal to the configuration index).
    hip_axis, knee_axis : float
        +1 if the joint rotates about +y in the world at the neutral configuration, -1 for -y.
    femur_length, tibia_length : float [m]
        Hip centre to knee centre and knee centre to foot, in the sagittal plane.
    femur_mass, tibia_mass : float [kg]
    """

    name: str
    hip_joint: str
    knee_joint: str
    foot_frame: str
    hip_index: int
    knee_index: int
    hip_axis: float
    knee_axis: float
    femur_length: float
    tibia_length: float
    femur_mass: float
    tibia_mass: float


@dataclass(frozen=True)
class StanceMap:
    """The affine map between paper coordinates and Pinocchio's angles for one stance leg.

    theta = A @ q + theta0, with theta = q_pin[2:] (pitch, then the joints in Pinocchio's order).
    """

    stance: str
    A: np.ndarray
    A_inv: np.ndarray
    theta0: np.ndarray
    #: PAPER_POINTS -> name of the model point in :attr:`Biped.planar_points`
    point_names: dict[str, str]


@dataclass(frozen=True)
class PointKinematics:
    """Position, velocity and Jacobian of a point in the stance frame (paper coordinates).

    Attributes
    ----------
    position : (..., 2) array [m]
    velocity : (..., 2) array [m/s], or None if no dq was given
    jacobian : (..., 2, 5) array, d position / d q
    """

    position: np.ndarray
    velocity: np.ndarray | None
    jacobian: np.ndarray


def as_samples(x: object, name: str, width: int) -> tuple[np.ndarray, bool]:
    """Return ``x`` as a float (N, width) array and whether it was one sample of shape (width,)."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 1 and a.shape[0] == width:
        out, single = a[None, :], True
    elif a.ndim == 2 and a.shape[1] == width:
        out, single = a, False
    else:
        raise InvalidArgumentError(
            f"{name} has shape {a.shape}; expected ({width},) for one sample or (N, {width})"
        )
    if not np.all(np.isfinite(out)):
        raise InvalidArgumentError(f"{name} contains NaN or infinite values")
    return out, single


def check_stance(stance: str) -> str:
    if stance not in STANCES:
        raise InvalidArgumentError(f"stance={stance!r}; expected one of {STANCES}")
    return stance


def other_leg(stance: str) -> str:
    return STANCES[1 - STANCES.index(check_stance(stance))]


class Biped:
    """A planar point-foot biped: Pinocchio model, legs, limits and the paper's coordinates.

    Build it with :func:`load_rabbit` or :func:`load_biped`.

    Attributes
    ----------
    urdf_path : pathlib.Path
    model : pinocchio.Model
        Planar floating base (``base_x``, ``base_z``, ``base_pitch``) plus the URDF's joints.
    visual_model : pinocchio.GeometryModel
        The URDF's visual geometry, attached to ``model``.
    legs : dict[str, Leg]
        ``"left"`` and ``"right"``.
    head_frame : str or None
        The frame that ends the torso segment (None: the torso COM direction is used).
    torso_length : float [m]
        Hip (midpoint of the hip centres) to head.
    torso_mass, total_mass : float [kg]
    joint_limits : dict[str, JointLimits]
        Per actuated joint, from the URDF.
    planar_points : PlanarPoints
        Closed-form kinematics of the model's points relative to the base origin.
    name : str
        Built-in name, spec or URDF stem (the URDF's robot name otherwise).
    lock : dict[str, float]
        Joints locked at angles [rad] (removed from the model).
    limit_defaults : dict
        The robot spec's defaults for :class:`~rabbit_pin.problem.Limits`.
    knee_direction : float
        +1 if the knees bend forward (human-like, q2, q5 >= 0), -1 backward.
    """

    def __init__(
        self,
        urdf_path: str | Path,
        legs: Mapping[str, tuple[str, str, str]] | None = None,
        head_frame: str | None = None,
        lock: Mapping[str, float] | None = None,
        name: str | None = None,
        limit_defaults: Mapping | None = None,
        knee_direction: float = 1.0,
    ) -> None:
        tree = read_urdf(urdf_path)
        self.urdf_path = tree.path
        self.lock = dict(lock or {})
        if self.lock:
            tree = lock_joints(tree, self.lock)
        self.model, self.visual_model = _build_models(tree, self.lock)
        self.name = name or self.model.name
        self.limit_defaults = dict(limit_defaults or {})
        if knee_direction not in (1.0, -1.0):
            raise InvalidArgumentError(f"knee_direction={knee_direction!r}; expected 1 or -1")
        self.knee_direction = float(knee_direction)
        self.data = self.model.createData()
        self.joint_limits: dict[str, JointLimits] = dict(tree.limits)
        self.total_mass = float(pin.computeTotalMass(self.model))
        q0 = pin.neutral(self.model)
        pin.forwardKinematics(self.model, self.data, q0)
        pin.updateFramePlacements(self.model, self.data)
        pin.computeJointJacobians(self.model, self.data, q0)
        self._axes = _check_axes(self.model, self.data, tree)
        self.legs = _identify_legs(self, tree, legs)
        self.head_frame = _identify_head(self, tree, head_frame)
        self.planar_points = _planar_points(self)
        self._maps = {s: _stance_map(self, s) for s in STANCES}
        self.torso_mass = float(self.model.inertias[self.model.getJointId("base_pitch")].mass)
        p = self.planar_points.positions(np.zeros((1, self.model.nv - 2)))[0]
        self.torso_length = float(
            np.linalg.norm(p[self.planar_points.index("head")] - p[self.planar_points.index("hip")])
        )

    # ------------------------------------------------------------------ description
    def __repr__(self) -> str:
        return f"Biped({self.model.name!r}, {self.urdf_path}, mass={self.total_mass:.3f} kg)"

    def summary(self) -> str:
        """A human-readable description of the model (what ``rabbit-pin info`` prints)."""
        lines = [
            f"robot      {self.model.name}  ({self.urdf_path})",
            f"pinocchio  nq={self.model.nq} nv={self.model.nv}  base: " + ", ".join(BASE_JOINTS),
            f"mass       total {self.total_mass:.3f} kg, torso {self.torso_mass:.3f} kg, "
            f"torso length {self.torso_length:.4f} m (head frame: {self.head_frame})",
        ]
        for leg in self.legs.values():
            lines.append(
                f"{leg.name:<6}     hip {leg.hip_joint!r}  knee {leg.knee_joint!r}  foot "
                f"{leg.foot_frame!r}; femur {leg.femur_length:.4f} m {leg.femur_mass:.3f} kg, "
                f"tibia {leg.tibia_length:.4f} m {leg.tibia_mass:.3f} kg"
            )
        lines.append("limits     joint          lower   upper  effort  velocity")
        for name, lim in self.joint_limits.items():
            lines.append(
                f"           {name:<12} {lim.lower:7.3f} {lim.upper:7.3f} {lim.effort:7.1f} "
                f"{lim.velocity:8.2f}"
            )
        return "\n".join(lines)

    @property
    def n_theta(self) -> int:
        """Number of angles in Pinocchio's configuration: pitch plus the joints."""
        return self.model.nv - 2

    def stance_map(self, stance: str) -> StanceMap:
        return self._maps[check_stance(stance)]

    # ------------------------------------------------------------------ coordinates
    def theta(self, q: np.ndarray, stance: str = "left") -> np.ndarray:
        """Pinocchio's pitch and joint angles, q_pin[2:], (N, n) for paper q (N, 5)."""
        m = self.stance_map(stance)
        return q @ m.A.T + m.theta0

    def configuration(
        self, q: object, stance: str = "left", foot: object = (0.0, 0.0)
    ) -> np.ndarray:
        """Pinocchio configuration for paper coordinates with the stance foot at ``foot``.

        Parameters
        ----------
        q : (5,) or (N, 5) array [rad]
        stance : "left" or "right"
        foot : (2,) array [m]
            World (x, z) of the stance foot.

        Returns
        -------
        (nq,) or (N, nq) array
        """
        qs, single = as_samples(q, "q", 5)
        theta = self.theta(qs, stance)
        foot_rel = self._point(theta, self.stance_map(stance).point_names["stance_foot"])
        base = np.asarray(foot, dtype=float)[None, :] - foot_rel
        out = np.concatenate((base, theta), axis=1)
        return out[0] if single else out

    def velocity(self, q: object, dq: object, stance: str = "left") -> np.ndarray:
        """Pinocchio velocity for paper (q, dq), the stance foot at rest. (nv,) or (N, nv)."""
        qs, single = as_samples(q, "q", 5)
        dqs, _ = as_samples(dq, "dq", 5)
        v = self._velocity(qs, dqs, stance)
        return v[0] if single else v

    def acceleration(self, q: object, dq: object, ddq: object, stance: str = "left") -> np.ndarray:
        """Pinocchio acceleration for paper (q, dq, ddq), stance foot acceleration zero."""
        qs, single = as_samples(q, "q", 5)
        dqs, _ = as_samples(dq, "dq", 5)
        ddqs, _ = as_samples(ddq, "ddq", 5)
        m = self.stance_map(stance)
        theta, dth, ddth = self.theta(qs, stance), dqs @ m.A.T, ddqs @ m.A.T
        k = self.planar_points.index(m.point_names["stance_foot"])
        terms = self.planar_points.terms(theta)
        jac = self.planar_points.jacobians(theta, terms)[:, k]
        bias = self.planar_points.bias_accelerations(theta, dth, terms)[:, k]
        a_base = -(np.einsum("nij,nj->ni", jac, ddth) + bias)
        a = np.concatenate((a_base, ddth), axis=1)
        return a[0] if single else a

    def paper_coordinates(
        self, q_pin: object, v_pin: object | None = None, stance: str = "left"
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Paper (q, dq) for a Pinocchio state, seen from ``stance``.

        ``dq`` is computed from the angle rates only (it assumes the stance foot at rest);
        None if ``v_pin`` is None.
        """
        nq = self.model.nq
        qp, single = as_samples(q_pin, "q_pin", nq)
        m = self.stance_map(stance)
        q = (qp[:, 2:] - m.theta0) @ m.A_inv.T
        dq = None
        if v_pin is not None:
            vp, _ = as_samples(v_pin, "v_pin", nq)
            dq = vp[:, 2:] @ m.A_inv.T
        if single:
            return q[0], (None if dq is None else dq[0])
        return q, dq

    def relabel(self, q: object, stance: str = "left") -> np.ndarray:
        """The same posture in the coordinates of the other stance leg (CONVENTIONS' q+).

        For RABBIT this is ``(phi5, q5, -q4, -q3, q2)``.
        """
        qs, single = as_samples(q, "q", 5)
        qn, _ = self.paper_coordinates(self.configuration(qs, stance), None, other_leg(stance))
        return qn[0] if single else qn

    # ------------------------------------------------------------------ kinematics
    def points(self, q: object, stance: str = "left") -> dict[str, np.ndarray]:
        """Positions in the stance frame (stance foot at the origin) of :data:`PAPER_POINTS`.

        Returns
        -------
        dict name -> (2,) or (N, 2) array [m]
        """
        qs, single = as_samples(q, "q", 5)
        m = self.stance_map(stance)
        pos = self.planar_points.positions(self.theta(qs, stance))
        foot = pos[:, self.planar_points.index(m.point_names["stance_foot"])]
        out = {}
        for name in PAPER_POINTS:
            p = pos[:, self.planar_points.index(m.point_names[name])] - foot
            out[name] = p[0] if single else p
        return out

    def point_kinematics(
        self, name: str, q: object, dq: object | None = None, stance: str = "left"
    ) -> PointKinematics:
        """Position, velocity and Jacobian (w.r.t. paper q) of one of :data:`PAPER_POINTS`."""
        if name not in PAPER_POINTS:
            raise InvalidArgumentError(f"point {name!r}; expected one of {PAPER_POINTS}")
        qs, single = as_samples(q, "q", 5)
        m = self.stance_map(stance)
        pp = self.planar_points
        theta = self.theta(qs, stance)
        terms = pp.terms(theta)
        pos = np.einsum("pk,nki->npi", pp.incidence, terms)
        jac = pp.jacobians(theta, terms)
        i, f = pp.index(m.point_names[name]), pp.index(m.point_names["stance_foot"])
        position = pos[:, i] - pos[:, f]
        jacobian = (jac[:, i] - jac[:, f]) @ m.A
        velocity = None
        if dq is not None:
            dqs, _ = as_samples(dq, "dq", 5)
            velocity = np.einsum("nij,nj->ni", jacobian, dqs)
        if single:
            return PointKinematics(
                position[0], None if velocity is None else velocity[0], jacobian[0]
            )
        return PointKinematics(position, velocity, jacobian)

    def swing_foot(self, q: object, dq: object | None = None, stance: str = "left"):
        """Swing-foot position, velocity and Jacobian in the stance frame."""
        return self.point_kinematics("swing_foot", q, dq, stance)

    # ------------------------------------------------------------------ dynamics
    def inverse_dynamics(
        self, q: object, dq: object, ddq: object, stance: str = "left", derivatives: bool = False
    ) -> InverseDynamics:
        """Contact inverse dynamics; see :func:`rabbit_pin.dynamics.inverse_dynamics`."""
        from .dynamics import inverse_dynamics

        return inverse_dynamics(self, q, dq, ddq, stance, derivatives)

    def forward_dynamics(
        self, q: object, dq: object, u: object, stance: str = "left", tau_v: object = 0.0
    ) -> ForwardDynamics:
        """Single-support forward dynamics; see :func:`rabbit_pin.dynamics.forward_dynamics`."""
        from .dynamics import forward_dynamics

        return forward_dynamics(self, q, dq, u, stance, tau_v)

    def impact(self, q: object, dq: object, stance: str = "left") -> Impact:
        """Swing-foot strike and relabeling; see :func:`rabbit_pin.dynamics.impact`."""
        from .dynamics import impact

        return impact(self, q, dq, stance)

    # ------------------------------------------------------------------ internals
    def _point(self, theta: np.ndarray, model_point: str) -> np.ndarray:
        return self.planar_points.positions(theta)[:, self.planar_points.index(model_point)]

    def _velocity(self, q: np.ndarray, dq: np.ndarray, stance: str) -> np.ndarray:
        m = self.stance_map(stance)
        theta, dth = self.theta(q, stance), dq @ m.A.T
        k = self.planar_points.index(m.point_names["stance_foot"])
        jac = self.planar_points.jacobians(theta)[:, k]
        return np.concatenate((-np.einsum("nij,nj->ni", jac, dth), dth), axis=1)


# ---------------------------------------------------------------------- building
def _build_models(tree: URDFTree, lock: Mapping[str, float]) -> tuple[pin.Model, pin.GeometryModel]:
    path = str(tree.path)
    try:
        fixed = pin.buildModelFromUrdf(path)
        geom = pin.buildGeomFromUrdf(
            fixed, path, pin.GeometryType.VISUAL, package_dirs=mesh_package_dirs(tree.path)
        )
        if lock:
            q_ref = pin.neutral(fixed)
            ids = []
            for name, value in lock.items():
                jid = fixed.getJointId(name)
                q_ref[fixed.idx_qs[jid]] = value
                ids.append(jid)
            fixed, geom = pin.buildReducedModel(fixed, geom, ids, q_ref)
    except Exception as exc:  # pinocchio raises plain ValueError/RuntimeError
        raise URDFSyntaxError(tree.path, f"Pinocchio could not load it: {exc}") from None
    base = pin.Model()
    base.name = fixed.name
    parent = 0
    for name, jmodel in zip(
        BASE_JOINTS, (pin.JointModelPX(), pin.JointModelPZ(), pin.JointModelRY()), strict=True
    ):
        parent = base.addJoint(parent, jmodel, pin.SE3.Identity(), name)
    frame = base.addFrame(pin.Frame("base", parent, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    model, visual = pin.appendModel(
        base, fixed, pin.GeometryModel(), geom, frame, pin.SE3.Identity()
    )
    model.name = fixed.name
    return model, visual


def _check_axes(model: pin.Model, data: pin.Data, tree: URDFTree) -> dict[str, float]:
    """World rotation axis of every URDF joint at the neutral configuration: +1 (+y) or -1 (-y)."""
    axes = {}
    # Pinocchio numbers joints parents first, so a tilted hip is reported before its knee.
    for jid in range(1, model.njoints):
        name = model.names[jid]
        if name not in tree.limits:
            continue
        iv = model.idx_vs[jid]
        w = pin.getJointJacobian(model, data, jid, pin.ReferenceFrame.WORLD)[3:, iv]
        if abs(abs(w[1]) - 1.0) > 1e-9 or abs(w[0]) > 1e-9 or abs(w[2]) > 1e-9:
            raise JointAxisError(
                tree.path,
                f"{tree.axis_sources[name]} rotates about ({w[0]:.4g}, {w[1]:.4g}, {w[2]:.4g}) "
                "in the world at the neutral configuration; expected +y or -y (the "
                "sagittal-plane normal)",
            )
        axes[name] = float(np.sign(w[1]))
    return axes


def _xz(v: np.ndarray) -> np.ndarray:
    return np.array([v[0], v[2]])


def _joint_xz(robot: Biped, name: str) -> np.ndarray:
    return _xz(robot.data.oMi[robot.model.getJointId(name)].translation)


def _frame_xz(robot: Biped, name: str) -> np.ndarray:
    return _xz(robot.data.oMf[robot.model.getFrameId(name)].translation)


def _fixed_descendants(tree: URDFTree, link: str) -> list[str]:
    """Links hanging below ``link`` through fixed joints only."""
    out = []
    for j in tree.child_joints(link):
        jtype, _, child = tree.joints[j]
        if jtype == "fixed":
            out.append(child)
            out.extend(_fixed_descendants(tree, child))
    return out


def _moving_children(tree: URDFTree, link: str) -> list[str]:
    """Revolute joints below ``link``, looking through fixed joints."""
    out = []
    for j in tree.child_joints(link):
        jtype, _, child = tree.joints[j]
        if jtype == "revolute":
            out.append(j)
        else:
            out.extend(_moving_children(tree, child))
    return out


def _identify_legs(
    robot: Biped, tree: URDFTree, spec: Mapping[str, tuple[str, str, str]] | None
) -> dict[str, Leg]:
    model = robot.model
    if spec is None:
        hips = _moving_children(tree, tree.root_link)
        if len(hips) != 2:
            raise LegStructureError(
                tree.path,
                f"root link '{tree.root_link}' has {len(hips)} revolute joints below it "
                f"({', '.join(hips) or 'none'}); expected exactly two hips, one per leg",
            )
        found = []
        for hip in hips:
            femur = tree.joints[hip][2]
            knees = _moving_children(tree, femur)
            if len(knees) != 1:
                raise LegStructureError(
                    tree.path,
                    f"the leg of hip '{hip}' has {len(knees)} revolute joints below link "
                    f"'{femur}' ({', '.join(knees) or 'none'}); expected exactly one knee",
                )
            knee = knees[0]
            tibia = tree.joints[knee][2]
            below = _moving_children(tree, tibia)
            if below:
                raise LegStructureError(
                    tree.path,
                    f"the leg of hip '{hip}' has more than two joints: {', '.join(below)} below "
                    f"knee '{knee}'; expected hip, knee and a foot frame",
                )
            feet = _fixed_descendants(tree, tibia)
            named = [f for f in feet if "foot" in f.lower()]
            if len(feet) == 1:
                foot = feet[0]
            elif len(named) == 1:
                foot = named[0]
            else:
                raise LegStructureError(
                    tree.path,
                    f"the leg of hip '{hip}' and knee '{knee}' has "
                    f"{'no' if not feet else 'no unique'} foot frame below link '{tibia}' "
                    f"(candidates: {feet}); expected one link fixed to the tibia at the foot",
                )
            found.append((hip, knee, foot))
        spec = _name_legs(robot, found)
    legs = {}
    for side in STANCES:
        if side not in spec:
            raise LegStructureError(tree.path, f"legs spec has no {side!r} leg; expected {STANCES}")
        hip, knee, foot = spec[side]
        for kind, name in (("hip joint", hip), ("knee joint", knee)):
            if name not in tree.limits:
                raise LegStructureError(
                    tree.path,
                    f"{side} {kind} {name!r} is not a revolute joint of the URDF; "
                    f"candidates: {sorted(tree.limits)}",
                )
        if not model.existFrame(foot):
            raise LegStructureError(
                tree.path,
                f"{side} foot frame {foot!r} is not in the model; candidates: "
                f"{[f.name for f in model.frames if f.type == pin.FrameType.BODY]}",
            )
        hid, kid = model.getJointId(hip), model.getJointId(knee)
        above = model.parents[hid]
        if above != model.getJointId("base_pitch"):
            raise LegStructureError(
                tree.path,
                f"the {side} leg has joint {model.names[above]!r} between the torso and hip "
                f"{hip!r}: three joints; expected hip, knee and a foot frame (lock the extra "
                f"joint, e.g. [lock] {model.names[above]} = 0.0)",
            )
        below = [model.names[j] for j in range(1, model.njoints) if model.parents[j] == kid]
        if below:
            raise LegStructureError(
                tree.path,
                f"the {side} leg has more than two joints: {', '.join(below)} below knee "
                f"{knee!r}; expected hip, knee and a foot frame (lock the extra joint)",
            )
        if model.parents[kid] != hid:
            raise LegStructureError(
                tree.path, f"{side} knee {knee!r} is not the child joint of hip {hip!r}"
            )
        if model.frames[model.getFrameId(foot)].parentJoint != kid:
            raise LegStructureError(
                tree.path, f"{side} foot frame {foot!r} is not attached to the tibia of {knee!r}"
            )
        p_hip, p_knee, p_foot = (
            _joint_xz(robot, hip),
            _joint_xz(robot, knee),
            _frame_xz(robot, foot),
        )
        legs[side] = Leg(
            name=side,
            hip_joint=hip,
            knee_joint=knee,
            foot_frame=foot,
            hip_index=int(model.idx_vs[hid]),
            knee_index=int(model.idx_vs[kid]),
            hip_axis=robot._axes[hip],
            knee_axis=robot._axes[knee],
            femur_length=float(np.linalg.norm(p_knee - p_hip)),
            tibia_length=float(np.linalg.norm(p_foot - p_knee)),
            femur_mass=float(model.inertias[hid].mass),
            tibia_mass=float(model.inertias[kid].mass),
        )
    return legs


def _name_legs(robot: Biped, found: list[tuple[str, str, str]]) -> dict[str, tuple[str, str, str]]:
    """Left is the leg at larger y (y points left when x is forward and z up), else by name."""
    y = [robot.data.oMf[robot.model.getFrameId(f)].translation[1] for _, _, f in found]
    if abs(y[0] - y[1]) > 1e-9:
        order = np.argsort(y)[::-1]
    else:
        is_right = ["right" in h.lower() or h.lower().startswith("r") for h, _, _ in found]
        order = [1, 0] if is_right[0] and not is_right[1] else [0, 1]
    return {"left": found[order[0]], "right": found[order[1]]}


def _identify_head(robot: Biped, tree: URDFTree, head: str | None) -> str | None:
    if head is not None:
        if not robot.model.existFrame(head):
            raise LegStructureError(tree.path, f"head frame {head!r} is not in the model")
        return head
    cands = _fixed_descendants(tree, tree.root_link)
    named = [c for c in cands if "head" in c.lower()]
    if len(named) == 1:
        return named[0]
    if len(cands) == 1:
        return cands[0]
    return None


def _planar_points(robot: Biped) -> PlanarPoints:
    """Terms of the closed-form kinematics of hips, knees, feet, mid-hip and head."""
    model, data = robot.model, robot.data
    base = model.getJointId("base_pitch")
    n = model.nv - 2

    def axis_row(jid: int) -> np.ndarray:
        row = np.zeros(n)
        while jid >= base:
            name = model.names[jid]
            row[model.idx_vs[jid] - 2] = 1.0 if jid == base else robot._axes[name]
            jid = model.parents[jid]
        return row

    def joint_pos(jid: int) -> np.ndarray:
        return _xz(data.oMi[jid].translation)

    terms: dict[tuple[int, str], tuple[np.ndarray, np.ndarray]] = {}
    points: dict[str, list[tuple[int, str]]] = {}

    def add_point(name: str, support: int, pos: np.ndarray) -> None:
        keys = []
        chain = []
        j = support
        while j >= base:
            chain.append(j)
            j = model.parents[j]
        chain.reverse()  # base ... support
        for a, b in zip(chain[:-1], chain[1:], strict=True):
            key = (a, model.names[b])
            terms.setdefault(key, (joint_pos(b) - joint_pos(a), axis_row(a)))
            keys.append(key)
        key = (support, name)
        terms.setdefault(key, (pos - joint_pos(support), axis_row(support)))
        keys.append(key)
        points[name] = keys

    hips = []
    for leg in robot.legs.values():
        hid, kid = model.getJointId(leg.hip_joint), model.getJointId(leg.knee_joint)
        add_point(f"{leg.name}_hip", model.parents[hid], joint_pos(hid))
        add_point(f"{leg.name}_knee", model.parents[kid], joint_pos(kid))
        fid = model.getFrameId(leg.foot_frame)
        add_point(f"{leg.name}_foot", model.frames[fid].parentJoint, _xz(data.oMf[fid].translation))
        hips.append(joint_pos(hid))
    mid = 0.5 * (hips[0] + hips[1])
    add_point("hip", base, mid)
    if robot.head_frame is not None:
        fid = model.getFrameId(robot.head_frame)
        if model.frames[fid].parentJoint != base:
            raise LegStructureError(
                robot.urdf_path, f"head frame {robot.head_frame!r} is not fixed to the torso"
            )
        head = _xz(data.oMf[fid].translation)
    else:
        com = _xz(model.inertias[base].lever)
        if np.linalg.norm(com - mid) < 1e-6:
            raise LegStructureError(
                robot.urdf_path,
                "no head frame and the torso COM is at the hip: the torso direction is undefined",
            )
        head = com
    add_point("head", base, head)
    keys = list(terms)
    names = tuple(points)
    incidence = np.zeros((len(names), len(keys)))
    for i, name in enumerate(names):
        for key in points[name]:
            incidence[i, keys.index(key)] = 1.0
    return PlanarPoints(
        names=names,
        r0=np.array([terms[k][0] for k in keys]),
        angle_rows=np.array([terms[k][1] for k in keys]),
        incidence=incidence,
    )


def _stance_map(robot: Biped, stance: str) -> StanceMap:
    """theta = A q + theta0 from the segment pitches phi = C theta + phi0 and q = L phi."""
    model = robot.model
    st, sw = robot.legs[stance], robot.legs[other_leg(stance)]
    base = model.getJointId("base_pitch")
    n = model.nv - 2

    def pitch_row(jid: int) -> np.ndarray:
        row = np.zeros(n)
        while jid >= base:
            row[model.idx_vs[jid] - 2] = 1.0 if jid == base else robot._axes[model.names[jid]]
            jid = model.parents[jid]
        return row

    names = {
        "stance_foot": f"{st.name}_foot",
        "stance_knee": f"{st.name}_knee",
        "stance_hip": f"{st.name}_hip",
        "hip": "hip",
        "head": "head",
        "swing_hip": f"{sw.name}_hip",
        "swing_knee": f"{sw.name}_knee",
        "swing_foot": f"{sw.name}_foot",
    }
    pos = robot.planar_points.positions(np.zeros((1, n)))[0]
    p = {k: pos[robot.planar_points.index(v)] for k, v in names.items()}
    # (lower end, upper end, link whose pitch the segment follows)
    segs = [
        ("stance_foot", "stance_knee", model.getJointId(st.knee_joint)),
        ("stance_knee", "stance_hip", model.getJointId(st.hip_joint)),
        ("hip", "head", base),
        ("swing_knee", "swing_hip", model.getJointId(sw.hip_joint)),
        ("swing_foot", "swing_knee", model.getJointId(sw.knee_joint)),
    ]
    C = np.array([pitch_row(link) for _, _, link in segs])
    phi0 = np.array([np.arctan2(*(p[b] - p[a])) for a, b, _ in segs])  # atan2(dx, dz)
    LC = PHI_TO_Q @ C
    if n != 5 or abs(np.linalg.det(LC)) < 1e-9:
        raise LegStructureError(
            robot.urdf_path,
            f"the paper's five angles do not determine the model's {n} angles (pitch and joints); "
            "expected exactly one hip and one knee per leg",
        )
    A = np.linalg.inv(LC)
    return StanceMap(stance, A, LC, -A @ PHI_TO_Q @ phi0, names)


def load_biped(
    source: str | Path = "rabbit",
    legs: Mapping[str, tuple[str, str, str]] | None = None,
    head_frame: str | None = None,
    lock: Mapping[str, float] | None = None,
    spec: str | Path | Mapping | None = None,
) -> Biped:
    """Load a planar point-foot biped: a built-in robot, any URDF, or a robot spec file.

    Parameters
    ----------
    source : str or path
        ``"rabbit"``, ``"bolt"`` (example-robot-data's Bolt, hip abduction locked at 0), the
        path of a URDF, or the path of a spec TOML (``*.toml``, see :mod:`rabbit_pin.spec`).
    legs : {"left": (hip, knee, foot_frame), "right": (...)}, optional
        Names in the URDF; found automatically when omitted (two revolute chains of two joints
        below the root link, each with one link fixed to the tibia as the foot).
    head_frame : str, optional
        The frame at the top of the torso; by default a fixed child of the root named "head",
        else the torso COM gives the torso's direction.
    lock : {joint: angle [rad]}, optional
        Revolute joints held fixed (e.g. hip abduction), removed with ``pin.buildReducedModel``.
    spec : path of a spec TOML, or its content as a mapping, optional
        Legs, head frame, locks and limit defaults; the keyword arguments above override it.

    Raises
    ------
    URDFError subclasses, naming the file, element and value; RobotSpecError for a bad spec.
    """
    from dataclasses import replace

    from .spec import KNEE_DIRECTIONS, resolve_spec

    rs = resolve_spec(source, spec)
    if legs is not None:
        rs = replace(rs, legs={side: tuple(names) for side, names in legs.items()})
    if head_frame is not None:
        rs = replace(rs, head_frame=head_frame)
    if lock is not None:
        rs = replace(rs, lock={**rs.lock, **dict(lock)})
    return Biped(
        rs.urdf,
        rs.legs,
        rs.head_frame,
        lock=rs.lock,
        name=rs.name,
        limit_defaults=rs.limits,
        knee_direction=KNEE_DIRECTIONS[rs.knee or "forward"],
    )


def load_rabbit(urdf_path: str | Path | None = None) -> Biped:
    """RABBIT from ``models/rabbit.urdf`` (the paper's Table 1), or a RABBIT-like URDF."""
    if urdf_path is None:
        return Biped(rabbit_urdf_path(), name="rabbit")
    return Biped(urdf_path)
