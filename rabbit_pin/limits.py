"""The limit table, once: every path limit of a step as rows c(x) <= 0 with their Jacobians.

Both formulations (:mod:`rabbit_pin.formulations`) hand this module a sampled motion
(:class:`~rabbit_pin.formulations.base.Samples`: t, q, dq, ddq and their sensitivities to the
decision vector x) and the contact inverse dynamics along it; the rows and their Jacobians
follow by the chain rule. Every row is normalized by its limit so that rows of different units
are comparable:

=============  =============================================  ===============
kind           row                                            scale
=============  =============================================  ===============
torque         +-u_i - U                                      U
friction       +-F_x - mu F_z                                 robot weight
normal         F_min - F_z                                    robot weight
tau_v          +-tau_v - eps        (mode "bound")            1 N m
clearance      c(t) - d_box(p)      p on the swing tibia      clearance margin
clearance      c(t) - d_nosing      signed, tibia segment     clearance margin
speed          +-dq_i - V           (affine in q, dq)         V
joint_range    theta_j - upper, lower - theta_j (affine)      joint range
body           -d_flight(p)   p on the stance leg, torso,     clearance margin
                              swing femur (BODY_ROW_POINTS),  (at least 1 mm)
                              swing tibia (treads beyond +-1)
=============  =============================================  ===============

The body rows (:mod:`rabbit_pin.body`) keep points of the stance leg, the torso and the swing
femur out of the whole flight of stairs the robot can reach (distance to the nearest tread box
>= 0), and the swing tibia out of the treads beyond -1, 0, 1, which its clearance rows (the three
treads, the outer ones unbounded) do not see on narrow treads. They are
evaluated only when a formulation asks for the kind "body". The reported metric is exact
(:func:`rabbit_pin.body.body_clearance`: the signed distance of every segment).

The required clearance c(t) ramps from 0 at lift-off and touch-down (where the foot is on a
tread) to the margin over ``clearance_ramp * T`` (:func:`required_clearance`). The speed and
joint-range rows are affine in (q, dq): :func:`affine_rows` writes them as G x <= h for a motion
that is affine in x (the time polynomial, which hands them to the optimizer as linear
constraints) or for the local affine model of any other motion (the phase formulation).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .body import TIBIA_POINTS, body_rows, body_scale, offset_column, segment_points, stairs_of
from .model import Biped, other_leg
from .motion import Dynamics, Samples, chain_position
from .problem import ClimbProblem


@dataclass(frozen=True)
class Rows:
    """Constraint rows c <= 0 at a set of grid points.

    Attributes
    ----------
    values : (R,) array, normalized
    jacobian : (R, nx) array or None
    kind : (R,) array of str
    point : (R,) array
        The grid point of each row: time [s] (time polynomial) or phase (phase formulation).
    scale : (R,) array
        Multiply ``values`` by it to get physical units.
    slot : (R,) array of int
        The row's place among the rows of its point (its identity across grids).
    """

    values: np.ndarray
    jacobian: np.ndarray | None
    kind: np.ndarray
    point: np.ndarray
    scale: np.ndarray
    slot: np.ndarray

    def select(self, mask: np.ndarray) -> Rows:
        return Rows(
            self.values[mask],
            None if self.jacobian is None else self.jacobian[mask],
            self.kind[mask],
            self.point[mask],
            self.scale[mask],
            self.slot[mask],
        )

    @staticmethod
    def concatenate(parts: list[Rows]) -> Rows:
        jac = None if any(p.jacobian is None for p in parts) else [p.jacobian for p in parts]
        return Rows(
            np.concatenate([p.values for p in parts]),
            None if jac is None else np.vstack(jac),
            np.concatenate([p.kind for p in parts]),
            np.concatenate([p.point for p in parts]),
            np.concatenate([p.scale for p in parts]),
            np.concatenate([p.slot for p in parts]),
        )


def empty_rows(nx: int) -> Rows:
    return Rows(
        np.zeros(0), np.zeros((0, nx)), np.zeros(0, str), np.zeros(0), np.zeros(0), np.zeros(0, int)
    )


def joint_ranges(
    robot: Biped, problem: ClimbProblem
) -> list[tuple[np.ndarray, float, float, float, str]]:
    """Joint ranges as (row over q, offset, lower, upper, name): lower <= row.q + offset <= upper.

    The URDF range of every hip and knee (angles = A q + angles0), plus ``limits.knee`` on the
    paper's knee flexions q2 and q5 and ``limits.torso`` on the torso's angle from vertical,
    phi3 = q1 - q2 - q3 (name "torso"), when given.
    """
    m = robot.stance_map(problem.stance)
    st, sw = robot.legs[problem.stance], robot.legs[other_leg(problem.stance)]
    out = []
    for leg in (st, sw):
        for joint, index in ((leg.hip_joint, leg.hip_index), (leg.knee_joint, leg.knee_index)):
            lim = robot.joint_limits[joint]
            out.append((m.A[index - 2], m.angles0[index - 2], lim.lower, lim.upper, joint))
    if problem.limits.knee is not None:
        lo, hi = problem.limits.knee
        for k in (1, 4):
            row = np.zeros(5)
            row[k] = 1.0
            out.append((row, 0.0, lo, hi, f"q{k + 1}"))
    if problem.limits.torso is not None:
        lo, hi = problem.limits.torso
        out.append((TORSO_ROW, 0.0, lo, hi, "torso"))
    return out


#: phi3 = TORSO_ROW . q, the torso's angle from vertical (CONVENTIONS: q1 - q2 - q3).
TORSO_ROW = np.array([1.0, -1.0, -1.0, 0.0, 0.0])


def required_clearance(problem: ClimbProblem, t: np.ndarray, T: float) -> np.ndarray:
    """The clearance the swing tibia needs at times t of a step of duration T [m]."""
    lim = problem.limits
    ramp = lim.clearance_ramp * T
    # min(max(., 0), 1) is np.clip's result, without its Python overhead
    return lim.clearance * np.minimum(np.maximum(np.minimum(t, T - t) / ramp, 0.0), 1.0)


def _clearance_rate(problem: ClimbProblem, t: np.ndarray, T: float):
    """d required_clearance / dt and / dT (where the ramp is not clipped)."""
    lim = problem.limits
    f = lim.clearance_ramp
    first = t <= T - t
    m = np.where(first, t, T - t)
    ratio = m / (f * T)
    live = lim.clearance * ((ratio > 0.0) & (ratio < 1.0))
    d_dt = live * np.where(first, 1.0, -1.0) / (f * T)
    d_dT = live * (np.where(first, 0.0, 1.0) / (f * T) - m / (f * T**2))
    return d_dt, d_dT


#: A path row joins a round when its normalized value exceeds -threshold (kind -> threshold;
#: a kind not listed, e.g. tau_v, is always in).
ROW_THRESHOLDS = {
    "torque": 0.3,
    "friction": 0.25,
    "normal": 0.3,
    "clearance": 3.0,
    "speed": 0.3,
    "joint_range": 0.1,
    "torso": 0.1,
}


#: Limits that depend on the configuration alone, which the boundary posture fixes at lift-off
#: and touch-down (and may touch: a straight knee, a foot on its tread).
BOUNDARY_KINDS = ("clearance", "joint_range", "torso")


def near_rows(form, rows: Rows, lin_values: np.ndarray, lin_info: Rows, kept: set):
    """Masks of the nonlinear and linear path rows an optimizer run carries: those within
    :data:`ROW_THRESHOLDS` of their limit (every tau_v row), and those in ``kept`` (the
    :func:`row_keys` of rows that joined an earlier run, which this adds them to). Rows of
    :data:`BOUNDARY_KINDS` at lift-off and touch-down are left out: the boundary posture fixes
    them, and a constant row at its limit that rounding puts 2e-17 over it (level ground's
    straight knees) is an inconsistent linearization on which SLSQP's line search fails."""
    known = np.fromiter(kept, dtype=complex, count=len(kept))
    keys, lkeys = row_keys(rows, False), row_keys(lin_info, True)
    mask = ((rows.values > -_thresholds(rows.kind)) | np.isin(keys, known)) & ~_at_ends(form, rows)
    lmask = ((lin_values > -_thresholds(lin_info.kind)) | np.isin(lkeys, known)) & ~_at_ends(
        form, lin_info
    )
    kept.update(keys[mask].tolist())
    kept.update(lkeys[lmask].tolist())
    return mask, lmask


def _at_ends(form, rows: Rows) -> np.ndarray:
    """Rows of :data:`BOUNDARY_KINDS` at lift-off or touch-down (none when the ends are free:
    then the optimizer moves them)."""
    if not getattr(form, "fixed_ends", True):
        return np.zeros(len(rows.kind), dtype=bool)
    return np.isin(rows.kind, BOUNDARY_KINDS) & ((rows.point <= 0.0) | (rows.point >= form.end))


def _thresholds(kinds: np.ndarray) -> np.ndarray:
    """Each row's :data:`ROW_THRESHOLDS` entry (inf for a kind not listed: always in)."""
    thr = np.full(kinds.shape, np.inf)
    for kind in np.unique(kinds):
        thr[kinds == kind] = ROW_THRESHOLDS.get(str(kind), np.inf)
    return thr


def row_keys(rows: Rows, linear: bool) -> np.ndarray:
    """A row's identity across grids and runs, as one complex number: its point (real part)
    and its slot among the point's rows (imaginary part, offset for the linear rows)."""
    return rows.point + 1j * (rows.slot + (LINEAR_KEY_OFFSET if linear else 0))


#: Offset of the linear rows' slots in :func:`row_keys` (every nonlinear slot is below it).
LINEAR_KEY_OFFSET = 1_000_000


def path_rows(
    robot: Biped,
    problem: ClimbProblem,
    s: Samples,
    dyn: Dynamics,
    kinds: tuple[str, ...],
    jac: bool,
) -> Rows:
    """The nonlinear rows of ``kinds`` (of torque, friction, normal, tau_v, clearance, body) at
    the samples, laid out sample by sample."""
    lim = problem.limits
    n = len(s.t)
    vals, jacs, blocks = [], [], []  # (n, w) values, (n, w, nx) Jacobians, (kind, w, scale)

    def add(kind, value, scale, d=None):
        vals.append(value)
        blocks.append((kind, value.shape[1], scale))
        if jac:
            jacs.append(d)

    # torque, friction, normal and tau_v: rows L (grf, tau) + c, one product for all
    L, c, dyn_blocks = _dynamic_rows(
        tuple(k for k in DYNAMIC_ROWS if k in kinds),
        lim.torque,
        lim.mu,
        lim.normal_force,
        lim.tau_v,
        robot.total_mass * 9.81,
    )
    if dyn_blocks:
        vals.append(np.concatenate((dyn.idd.grf, dyn.idd.tau), axis=1) @ L.T + c)
        blocks.extend(dyn_blocks)
        if jac:
            d = dyn.d_dx
            if d is None:
                d = np.concatenate((dyn.dgrf_dx, dyn.dtau_dx), axis=1)
            jacs.append(L @ d)
    if "clearance" in kinds and lim.clearance > 0.0 and s.interior.any():
        for value, d in _clearance_rows(robot, problem, s, jac):
            add("clearance", value, lim.clearance, d)
    if "body" in kinds:
        scale = body_scale(problem)
        for value, d in body_rows(robot, problem, s, jac, scale):
            add("body", value, scale, d)
    if not vals:
        return empty_rows(len(s.jq[0, 0]) if jac else 0)
    values = np.concatenate(vals, axis=1).ravel()
    kind, scale, slot = _layout(tuple(blocks), n)
    point = np.repeat(s.points, len(values) // n)
    J = np.concatenate(jacs, axis=1).reshape(len(values), -1) if jac else None
    return Rows(values, J, kind, point, scale, slot)


#: The path-row kinds that are affine functions of (grf, tau), in their order in a sample.
DYNAMIC_ROWS = ("torque", "friction", "normal", "tau_v")


@functools.lru_cache(maxsize=64)
def _dynamic_rows(kinds: tuple, U: float, mu: float, f_min: float, eps: float, W: float):
    """(L (r, 7), c (r,), blocks): the rows of ``kinds`` (of :data:`DYNAMIC_ROWS`) as
    L (F_x, F_z, tau1..tau5) + c, normalized, with their (kind, width, scale) blocks (read-only,
    built once per limits):

    =========  ======================================  =====
    torque     (+-u_i - U) / U, i = 1..4                U
    friction   (+-F_x - mu F_z) / W                     W
    normal     (F_min - F_z) / W                        W
    tau_v      +-tau_v - eps                            1
    =========  ======================================  =====
    """
    L, c, blocks = [], [], []
    e = np.eye(7)  # unit rows over (F_x, F_z, tau1..tau5)
    if "torque" in kinds:
        for sign in (1.0, -1.0):
            L += [sign * e[3 + i] / U for i in range(4)]
            c += [-1.0] * 4
            blocks.append(("torque", 4, U))
    if "friction" in kinds:
        for sign in (1.0, -1.0):
            L.append((sign * e[0] - mu * e[1]) / W)
            c.append(0.0)
            blocks.append(("friction", 1, W))
    if "normal" in kinds:
        L.append(-e[1] / W)
        c.append(f_min / W)
        blocks.append(("normal", 1, W))
    if "tau_v" in kinds:
        for sign in (1.0, -1.0):
            L.append(sign * e[2])
            c.append(-eps)
            blocks.append(("tau_v", 1, 1.0))
    L, c = np.array(L).reshape(-1, 7), np.array(c)
    L.flags.writeable = c.flags.writeable = False
    return L, c, tuple(blocks)


@functools.lru_cache(maxsize=64)
def _layout(blocks: tuple, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The kind, scale and slot of every row of :func:`path_rows` (read-only, built once per
    layout): each of the n samples has the blocks (kind, width, scale) in the same order."""
    names, widths, scales = zip(*blocks, strict=True)
    per = sum(widths)
    out = []
    for pattern in (np.repeat(names, widths), np.repeat(scales, widths), np.arange(per)):
        rows = np.empty((n, per), dtype=pattern.dtype)
        rows[...] = pattern
        rows.flags.writeable = False
        out.append(rows.reshape(-1))
    return tuple(out)


def _clearance_rows(robot: Biped, problem: ClimbProblem, s: Samples, jac: bool):
    """[(values (N, P B + C), Jacobian (N, P B + C, nx) or None)]: the swing tibia against the
    stairs, one block: each of its P points (:data:`~rabbit_pin.body.TIBIA_POINTS`) against
    each of the B tread boxes (columns (point, box)), then the whole segment against each of
    the C nosings (points alone can straddle an edge). The stairs are at the samples' foot
    offset when it is a decision variable (:func:`~rabbit_pin.body.stairs_of`)."""
    stairs, m = stairs_of(problem, s), problem.limits.clearance
    q, T = s.q, s.duration
    n = len(q)
    # the swing foot, knee and TIBIA_POINTS as x + i z, with d/dq (n, 2 + P, 5)
    tibia = segment_points(robot, problem.stance, "swing_foot", "swing_knee", _TIBIA)
    pos, jpos = tibia(q)
    foot, knee, pts, jp = pos[:, 0], pos[:, 1], pos[:, 2:], jpos[:, 2:]
    d_box, gx, gz = stairs.box_distances_xz(pts.real, pts.imag)  # (n, P, B) each
    d_nosing, normal, along = stairs.nosing_distances_complex(foot, knee)  # (n, C) each
    d = np.concatenate((d_box.reshape(n, -1), d_nosing), axis=1)
    val = (required_clearance(problem, s.t, T)[:, None] - d) / m
    outside_step = ~s.interior  # inactive at lift-off and touch-down
    val[outside_step] = -1.0
    if not jac:
        return [(val, None)]
    # d d / d q: the distance's gradient . d p / d q, per (point, box) and per nosing (whose
    # nearest point is at ``along`` between the foot and the knee)
    dd_box = gx[..., None] * jp.real[:, :, None] + gz[..., None] * jp.imag[:, :, None]
    jseg = jpos[:, None, 0] + along[..., None] * (jpos[:, None, 1] - jpos[:, None, 0])
    dd_nosing = (normal.conj()[..., None] * jseg).real
    dd_dq = np.concatenate((dd_box.reshape(n, -1, 5), dd_nosing), axis=1) * (-1.0 / m)
    dd = chain_position(dd_dq, s)
    if s.dt_dx is not None:  # the phase formulation: t and T depend on x
        d_dt, d_dT = _clearance_rate(problem, s.t, T)
        dd += ((d_dt[:, None] * s.dt_dx + d_dT[:, None] * s.dT_dx[None, :]) / m)[:, None, :]
    # the foot offset moves every point against the stairs by +offset in x
    shift = offset_column(np.concatenate((gx.reshape(n, -1), normal.real), axis=1) / -m, s)
    if shift is not None:
        dd += shift
    dd[outside_step] = 0.0
    return [(val, dd)]


#: The swing tibia's points of the clearance rows: its foot and knee (the nosing rows'
#: segment), then :data:`~rabbit_pin.body.TIBIA_POINTS`.
_TIBIA = (0.0, 1.0, *TIBIA_POINTS)


def affine_rows(
    problem: ClimbProblem,
    ranges: list,
    points: np.ndarray,
    q0: np.ndarray,
    dq0: np.ndarray,
    jq: np.ndarray,
    jdq: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, Rows]:
    """Speed and joint-range rows as  G x <= h  (normalized), laid out block by block (one
    block of len(points) rows per limit), for the motion q = q0 + jq x, dq = dq0 + jdq x."""
    lim = problem.limits
    n = len(points)
    G, h, kinds, scales, pts = [], [], [], [], []
    speed = lim.speed
    for k in range(5):
        for sign in (1.0, -1.0):
            G.append(sign * jdq[:, k, :] / speed)
            h.append(1.0 - sign * dq0[:, k] / speed)
            kinds.append(["speed"] * n)
            scales.append([speed] * n)
            pts.append(points)
    for row_q, off, lo, hi, name in ranges:
        width = hi - lo
        blk = np.einsum("k,jkx->jx", row_q, jq)
        const = q0 @ row_q + off
        G += [blk / width, -blk / width]
        h += [(hi - const) / width, (const - lo) / width]
        kinds += [["torso" if name == "torso" else "joint_range"] * n] * 2
        scales += [[width] * n] * 2
        pts += [points, points]
    G = np.concatenate(G)
    h = np.concatenate(h)
    info = Rows(
        np.zeros(len(h)),
        None,
        np.concatenate(kinds),
        np.concatenate(pts),
        np.concatenate(scales),
        np.repeat(np.arange(len(kinds)), n),
    )
    return G, h, info
