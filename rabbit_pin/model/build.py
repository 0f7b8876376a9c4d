"""URDF -> Pinocchio model of a planar biped, and the maps to the paper's coordinates.

The Pinocchio model has a planar floating base made of three separate joints, ``base_x`` (PX),
``base_z`` (PZ) and ``base_pitch`` (RY), with the URDF's root link (the torso) appended on the
last one. (In pin 4.1 a ``JointModelComposite`` of the same three gives correct RNEA but wrong
analytic derivatives.) Its configuration is therefore

    q_pin = (x, z, pitch, joint angles...)    and    v_pin = dq_pin/dt,  nq = nv = 3 + n_joints

For a given stance leg the map between the pitch and joint angles angles = q_pin[2:] and the
paper's q is affine, angles = A q + angles0 (:class:`StanceMap`), read off the model at its neutral
configuration: every hip and knee axis must be +-y in the world, the segment angles are those
between joint centres projected on x-z.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import JointAxisError, LegStructureError, URDFSyntaxError
from .coordinates import BASE_JOINTS, STANCES, xz
from .kinematics import PlanarPoints
from .maps import StanceMap, read_planar_points, stance_map
from .urdf import URDFTree, mesh_package_dirs

#: The shortest femur or tibia accepted [m] (hip to knee, knee to foot, in the sagittal plane).
MIN_SEGMENT_LENGTH = 1e-3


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
class PlanarModel:
    """Everything :func:`build_planar_model` reads off a URDF tree.

    Attributes
    ----------
    model : pinocchio.Model
        Planar floating base (``base_x``, ``base_z``, ``base_pitch``) plus the URDF's joints.
    visual_model : pinocchio.GeometryModel
    axes : dict joint -> +1 (+y) or -1 (-y)
    legs : dict[str, Leg]
    head_frame : str or None
    planar_points : PlanarPoints
    maps : dict stance -> StanceMap
    """

    model: pin.Model
    visual_model: pin.GeometryModel
    axes: dict[str, float]
    legs: dict[str, Leg]
    head_frame: str | None
    planar_points: PlanarPoints
    maps: dict[str, StanceMap]


class _Parts:
    """The model as it is being read (the steps below fill it in order)."""

    def __init__(self, model: pin.Model, path: Path) -> None:
        self.model, self.data, self.urdf_path = model, model.createData(), path
        q0 = pin.neutral(model)
        pin.forwardKinematics(model, self.data, q0)
        pin.updateFramePlacements(model, self.data)
        pin.computeJointJacobians(model, self.data, q0)
        self.axes: dict[str, float] = {}
        self.legs: dict[str, Leg] = {}
        self.head_frame: str | None = None
        self.planar_points: PlanarPoints | None = None


def build_planar_model(
    tree: URDFTree,
    lock: Mapping[str, float],
    legs: Mapping[str, tuple[str, str, str]] | None = None,
    head_frame: str | None = None,
) -> PlanarModel:
    """The planar Pinocchio model of a (lock-reduced) URDF tree, its legs and stance maps.

    Raises
    ------
    URDFSyntaxError, JointAxisError, LegStructureError
    """
    model, visual = _build_models(tree, lock)
    r = _Parts(model, tree.path)
    r.axes = _check_axes(model, r.data, tree)
    r.legs = _identify_legs(r, tree, legs)
    r.head_frame = _identify_head(r, tree, head_frame)
    r.planar_points = read_planar_points(r)
    maps = {s: stance_map(r, s) for s in STANCES}
    return PlanarModel(model, visual, r.axes, r.legs, r.head_frame, r.planar_points, maps)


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


def _joint_xz(robot: _Parts, name: str) -> np.ndarray:
    return xz(robot.data.oMi[robot.model.getJointId(name)].translation)


def _frame_xz(robot: _Parts, name: str) -> np.ndarray:
    return xz(robot.data.oMf[robot.model.getFrameId(name)].translation)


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


def _find_legs(robot: _Parts, tree: URDFTree) -> dict[str, tuple[str, str, str]]:
    """Two chains of two revolute joints below the root link, each with a foot frame."""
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
    return _name_legs(robot, found)


def _identify_legs(
    robot: _Parts, tree: URDFTree, spec: Mapping[str, tuple[str, str, str]] | None
) -> dict[str, Leg]:
    model = robot.model
    if spec is None:
        spec = _find_legs(robot, tree)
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
        for segment, a, b, length in (
            ("femur", f"hip {hip!r}", f"knee {knee!r}", np.linalg.norm(p_knee - p_hip)),
            ("tibia", f"knee {knee!r}", f"foot frame {foot!r}", np.linalg.norm(p_foot - p_knee)),
        ):
            if not length >= MIN_SEGMENT_LENGTH:
                raise LegStructureError(
                    tree.path,
                    f"the {side} {segment} is {length:.3g} m long in the sagittal plane ({a} to "
                    f"{b}); expected at least {MIN_SEGMENT_LENGTH} m (a leg segment of no "
                    "length cannot carry the step)",
                )
        legs[side] = Leg(
            name=side,
            hip_joint=hip,
            knee_joint=knee,
            foot_frame=foot,
            hip_index=int(model.idx_vs[hid]),
            knee_index=int(model.idx_vs[kid]),
            hip_axis=robot.axes[hip],
            knee_axis=robot.axes[knee],
            femur_length=float(np.linalg.norm(p_knee - p_hip)),
            tibia_length=float(np.linalg.norm(p_foot - p_knee)),
            femur_mass=float(model.inertias[hid].mass),
            tibia_mass=float(model.inertias[kid].mass),
        )
    return legs


def _name_legs(robot: _Parts, found: list[tuple[str, str, str]]) -> dict[str, tuple[str, str, str]]:
    """Left is the leg at larger y (y points left when x is forward and z up), else by name."""
    y = [robot.data.oMf[robot.model.getFrameId(f)].translation[1] for _, _, f in found]
    if abs(y[0] - y[1]) > 1e-9:
        order = np.argsort(y)[::-1]
    else:
        is_right = ["right" in h.lower() or h.lower().startswith("r") for h, _, _ in found]
        order = [1, 0] if is_right[0] and not is_right[1] else [0, 1]
    return {"left": found[order[0]], "right": found[order[1]]}


def _identify_head(robot: _Parts, tree: URDFTree, head: str | None) -> str | None:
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
