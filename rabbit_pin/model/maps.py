"""The maps between a planar Pinocchio model and the paper's coordinates.

* :func:`read_planar_points`: the closed-form kinematics (:class:`PlanarPoints`) of the hips,
  knees, feet, mid-hip and head, read once at the neutral configuration.
* :func:`stance_map`: angles = A q + angles0 for one stance leg, from the segment pitches
  phi = C angles + phi0 and q = PHI_TO_Q phi (constant offsets from the link geometry become
  angles0; y offsets drop out).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from ..errors import LegStructureError
from .coordinates import PHI_TO_Q, other_leg, xz
from .kinematics import PlanarPoints


class ModelParts(Protocol):
    """What the readers need of a model being built (see :mod:`rabbit_pin.model.build`)."""

    model: pin.Model
    data: pin.Data
    axes: dict[str, float]
    legs: dict
    head_frame: str | None
    planar_points: PlanarPoints | None
    urdf_path: object


@dataclass(frozen=True)
class StanceMap:
    """The affine map between paper coordinates and Pinocchio's angles for one stance leg.

    angles = A @ q + angles0, with angles = q_pin[2:] (pitch, then the joints in Pinocchio's order).
    """

    stance: str
    A: np.ndarray
    A_inv: np.ndarray
    angles0: np.ndarray
    #: PAPER_POINTS -> name of the model point in :attr:`Biped.planar_points`
    point_names: dict[str, str]


def read_planar_points(robot: ModelParts) -> PlanarPoints:
    """Terms of the closed-form kinematics of hips, knees, feet, mid-hip and head."""
    model, data = robot.model, robot.data
    base = model.getJointId("base_pitch")
    n = model.nv - 2

    def axis_row(jid: int) -> np.ndarray:
        row = np.zeros(n)
        while jid >= base:
            name = model.names[jid]
            row[model.idx_vs[jid] - 2] = 1.0 if jid == base else robot.axes[name]
            jid = model.parents[jid]
        return row

    def joint_pos(jid: int) -> np.ndarray:
        return xz(data.oMi[jid].translation)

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
        add_point(f"{leg.name}_foot", model.frames[fid].parentJoint, xz(data.oMf[fid].translation))
        hips.append(joint_pos(hid))
    mid = 0.5 * (hips[0] + hips[1])
    add_point("hip", base, mid)
    if robot.head_frame is not None:
        fid = model.getFrameId(robot.head_frame)
        if model.frames[fid].parentJoint != base:
            raise LegStructureError(
                robot.urdf_path, f"head frame {robot.head_frame!r} is not fixed to the torso"
            )
        head = xz(data.oMf[fid].translation)
    else:
        com = xz(model.inertias[base].lever)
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


def stance_map(robot: ModelParts, stance: str) -> StanceMap:
    """angles = A q + angles0 from the segment pitches phi = C angles + phi0 and q = L phi."""
    model = robot.model
    st, sw = robot.legs[stance], robot.legs[other_leg(stance)]
    base = model.getJointId("base_pitch")
    n = model.nv - 2

    def pitch_row(jid: int) -> np.ndarray:
        row = np.zeros(n)
        while jid >= base:
            row[model.idx_vs[jid] - 2] = 1.0 if jid == base else robot.axes[model.names[jid]]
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
