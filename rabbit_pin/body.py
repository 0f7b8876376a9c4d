"""The body against the stairs: every segment's exact distance to the whole flight (the metric
and the boundary check), and the optimizer's body rows.

The five segments (:data:`BODY_SEGMENTS`: stance tibia, stance femur, torso hip -> head, swing
femur, swing tibia) are measured against the flight of stairs with
:meth:`~rabbit_pin.stairs.Stairs.segment_clearance` (exact, penetration included). The body rows
(kind "body" of :func:`rabbit_pin.limits.path_rows`) keep points of the stance leg, the torso and
the swing femur out of every tread the robot can reach, and the swing tibia out of the treads
beyond -1, 0, 1 (its clearance rows see those three).

A ``problem`` here is anything with ``stairs``, ``stance``, ``duration`` and ``limits`` (a
:class:`~rabbit_pin.problem.ClimbProblem`); this module does not import the problem module, which
uses it.
"""

from __future__ import annotations

import copy
import dataclasses
import weakref

import numpy as np

from .model import Biped
from .model.kinematics import FixedPoints
from .motion import Samples, chain_position

#: Points along the swing tibia (0 = foot, 1 = knee) kept clear of the stairs.
TIBIA_POINTS = (0.0, 0.25, 0.5, 0.75, 1.0)
#: The body segments as (name, lower end, upper end) in :meth:`Biped.points` names.
BODY_SEGMENTS = (
    ("stance tibia", "stance_foot", "stance_knee"),
    ("stance femur", "stance_knee", "stance_hip"),
    ("torso", "hip", "head"),
    ("swing femur", "swing_hip", "swing_knee"),
    ("swing tibia", "swing_foot", "swing_knee"),
)
#: Points of the body rows as fractions along each segment (0 = lower end): the stance foot,
#: which stands on its tread, is left out, and so is the swing tibia (the clearance rows).
BODY_ROW_POINTS = {
    "stance tibia": (0.25, 0.5, 0.75, 1.0),
    "stance femur": (0.25, 0.5, 0.75, 1.0),
    "torso": (0.25, 0.5, 0.75, 1.0),
    "swing femur": (0.0, 0.25, 0.5, 0.75),
}


#: robot -> {(stance, lower, upper, fractions): FixedPoints}, built on first use.
_SEGMENT_POINTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def segment_points(
    robot: Biped, stance: str, lower: str, upper: str, fractions: tuple[float, ...]
) -> FixedPoints:
    """The kinematics of the points at ``fractions`` (0 = lower end) along the segment between
    two of :meth:`Biped.points`' points, in the stance frame (complex x + i z, with d/dq; built
    once per robot, stance and points)."""
    per = _SEGMENT_POINTS.setdefault(robot, {})
    key = (stance, lower, upper, tuple(fractions))
    if key not in per:
        m, pp = robot.stance_map(stance), robot.planar_points
        foot = pp.incidence[pp.index(m.point_names["stance_foot"])]
        lo, hi = (pp.incidence[pp.index(m.point_names[e])] - foot for e in (lower, upper))
        f = np.asarray(fractions, dtype=float)[:, None]
        per[key] = FixedPoints(pp, m.A, m.angles0, lo + f * (hi - lo))
    return per[key]


def body_clearance(robot: Biped, problem, q: np.ndarray, t=None, stance: str | None = None) -> dict:
    """Exact signed distance [m] of every body segment to the whole flight of stairs, (N,) per
    segment name (:data:`BODY_SEGMENTS`), at configurations q (N, 5); negative = inside.

    The feet stand on their treads, so the stance tibia's distance is 0 and the swing tibia's
    is 0 at lift-off and touch-down: with the times t (N,) given, the swing tibia counts only
    strictly between 0 and T (NaN at the ends). ``stance`` defaults to the problem's.
    """
    pts = robot.points(q, problem.stance if stance is None else stance)
    n = len(pts["hip"])
    a = np.concatenate([pts[lo] for _, lo, _ in BODY_SEGMENTS])
    b = np.concatenate([pts[hi] for _, _, hi in BODY_SEGMENTS])
    d = problem.stairs.segment_clearance(a, b).reshape(len(BODY_SEGMENTS), n)
    out = {name: d[i] for i, (name, _, _) in enumerate(BODY_SEGMENTS)}
    if t is not None:
        out["swing tibia"] = _between_the_ends(problem, t, out["swing tibia"])
    return out


def _between_the_ends(problem, t, swing: np.ndarray) -> np.ndarray:
    """The swing tibia's distances with NaN at lift-off and touch-down (t <= 0, t >= T), where
    its foot stands on a tread."""
    t = np.asarray(t, float)
    return np.where((t <= 0.0) | (t >= problem.duration), np.nan, swing)


def least_body_clearance(robot: Biped, problem, q: np.ndarray, t: np.ndarray) -> tuple:
    """Each body segment's least signed distance to the flight over the samples, as
    :func:`body_clearance` would give it (the swing tibia strictly between 0 and T; 0.0 for a
    segment with no sample), and the swing tibia's distance at every sample (NaN at the ends).

    Exact, and cheaper: only the swing tibia (the clearance metric needs every sample) is
    measured everywhere; the other segments only where their least can be
    (:meth:`~rabbit_pin.stairs.Stairs.least_segment_clearance`)."""
    pts = robot.points(q, problem.stance)
    stairs = problem.stairs
    least = {}
    for name, lo, hi in BODY_SEGMENTS:
        if name == "swing tibia":
            swing = _between_the_ends(problem, t, stairs.segment_clearance(pts[lo], pts[hi]))
            finite = np.isfinite(swing)
            least[name] = float(swing[finite].min()) if finite.any() else 0.0
        else:
            least[name] = stairs.least_segment_clearance(pts[lo], pts[hi]) if len(q) else 0.0
    return least, swing


def body_flight(robot: Biped, problem) -> np.ndarray:
    """The tread boxes the robot can reach from its stance foot (the body rows' stairs): treads
    -n .. n, the outer ones unbounded, with the bounded ones reaching beyond the farthest body
    point (the stance leg, then the longer of the torso and the swing leg)."""
    leg = max(leg.tibia_length + leg.femur_length for leg in robot.legs.values())
    reach = leg + max(robot.torso_length, leg)
    n = int(np.ceil(reach / problem.stairs.tread)) + 1
    return problem.stairs.boxes(-n, n)


def body_scale(problem) -> float:
    """The normalization of the body rows and metric [m]: the clearance margin, >= 1 mm."""
    return max(problem.limits.clearance, 1e-3)


def flight_beyond(robot: Biped, problem) -> np.ndarray:
    """The tread boxes of :func:`body_flight` other than -1, 0, 1: what the swing tibia's rows
    add to the three treads of its clearance rows (together they cover the whole flight the
    robot can reach)."""
    box = body_flight(robot, problem)
    n = (len(box) - 1) // 2
    return np.concatenate((box[: n - 1], box[n + 2 :]))


def stairs_of(problem, s: Samples):
    """The stairs the sampled motion is measured against: the problem's, moved to the samples'
    foot offset when that is a decision variable (``s.foot_offset``; not validated again: a
    trial point of the optimizer may lie outside the offset's bounds)."""
    if s.foot_offset is None:
        return problem.stairs
    # a fresh instance: its cached treads and nosings are those of the new offset
    stairs = object.__new__(type(problem.stairs))
    for f in dataclasses.fields(problem.stairs):
        object.__setattr__(stairs, f.name, getattr(problem.stairs, f.name))
    object.__setattr__(stairs, "foot_offset", float(s.foot_offset))
    return stairs


def offset_column(grad_x: np.ndarray, s: Samples) -> np.ndarray | None:
    """d (...) / d x through the foot offset, for rows whose derivative by the stairs' shift is
    ``grad_x`` (...,): (..., nx), or None when the offset is not a decision variable. Moving the
    stairs by -offset is moving the points by +offset: d row / d offset = d row / d p_x."""
    if s.doffset_dx is None:
        return None
    return grad_x[..., None] * s.doffset_dx


def body_rows(robot: Biped, problem, s: Samples, jac: bool, scale: float):
    """(values (N, P), Jacobian (N, P, nx)) of the points of :data:`BODY_ROW_POINTS` against
    the nearest box of :func:`body_flight`, and of the swing tibia's :data:`TIBIA_POINTS`
    against the nearest tread beyond -1, 0, 1 (:func:`flight_beyond`): -d / scale <= 0."""
    stairs = stairs_of(problem, s)
    if stairs is not problem.stairs:
        problem = copy.copy(problem)
        object.__setattr__(problem, "stairs", stairs)
    box = body_flight(robot, problem)
    ends = {name: (lo, hi) for name, lo, hi in BODY_SEGMENTS}
    out = []
    for name, fractions in BODY_ROW_POINTS.items():
        points = segment_points(robot, problem.stance, *ends[name], fractions)
        out.append(_nearest_box_rows(problem, s, points, box, jac, scale))
    # the swing tibia against the treads beyond -1, 0, 1 (its clearance rows see those three)
    tibia = segment_points(robot, problem.stance, "swing_foot", "swing_knee", TIBIA_POINTS)
    out.append(_nearest_box_rows(problem, s, tibia, flight_beyond(robot, problem), jac, scale))
    return out


def _nearest_box_rows(problem, s: Samples, points: FixedPoints, box, jac: bool, scale: float):
    """-d / scale of the ``points`` (their kinematics), d their distance to the nearest of the
    boxes, and its Jacobian (None unless jac)."""
    pos, jp = points(s.q)  # (n, P) and (n, P, 5), complex x + i z
    d, gx, gz = problem.stairs.box_distances_xz(pos.real, pos.imag, box)  # (n, P, K) each
    k = np.argmin(d, axis=-1)[..., None]
    dmin = np.take_along_axis(d, k, axis=-1)[..., 0]
    if not jac:
        return -dmin / scale, None
    gx, gz = (np.take_along_axis(g, k, axis=-1) for g in (gx, gz))  # (n, P, 1)
    dd_dq = gx * jp.real + gz * jp.imag  # (n, P, 5): grad d . d p / d q
    J = chain_position(dd_dq * (-1.0 / scale), s)
    shift = offset_column(-gx[..., 0] / scale, s)
    return -dmin / scale, J if shift is None else J + shift
