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

from dataclasses import dataclass

import numpy as np

from .body import TIBIA_POINTS, body_rows, body_scale, offset_column, stairs_of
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
    return lim.clearance * np.clip(np.minimum(t, T - t) / ramp, 0.0, 1.0)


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
    vals, jacs, kind_list, scales = [], [], [], []

    def add(kind, value, scale, d=None):
        vals.append(value)
        kind_list.append(np.full(value.shape, kind))
        scales.append(np.broadcast_to(scale, value.shape))
        if jac:
            jacs.append(d)

    W = robot.total_mass * 9.81
    dtau, dgrf = dyn.dtau_dx, dyn.dgrf_dx
    u, fx, fz = dyn.idd.u, dyn.idd.grf[:, 0], dyn.idd.grf[:, 1]
    U = lim.torque
    if "torque" in kinds:
        for sign in (1.0, -1.0):
            add("torque", (sign * u - U) / U, U, sign * dtau[:, 1:] / U if jac else None)
    if "friction" in kinds:
        for sign in (1.0, -1.0):
            val = (sign * fx - lim.mu * fz) / W
            add(
                "friction",
                val[:, None],
                W,
                (sign * dgrf[:, :1] - lim.mu * dgrf[:, 1:2]) / W if jac else None,
            )
    if "normal" in kinds:
        add("normal", ((lim.normal_force - fz) / W)[:, None], W, -dgrf[:, 1:2] / W if jac else None)
    if "tau_v" in kinds:
        for sign in (1.0, -1.0):
            add(
                "tau_v",
                (sign * dyn.idd.tau_v - lim.tau_v)[:, None],
                1.0,
                sign * dtau[:, :1] if jac else None,
            )
    if "clearance" in kinds and lim.clearance > 0.0 and np.any(s.interior):
        for value, d in _clearance_rows(robot, problem, s, jac):
            add("clearance", value, lim.clearance, d)
    if "body" in kinds:
        scale = body_scale(problem)
        for value, d in body_rows(robot, problem, s, jac, scale):
            add("body", value, scale, d)
    if not vals:
        return empty_rows(len(s.jq[0, 0]) if jac else 0)
    values = np.concatenate(vals, axis=1).ravel()
    kind = np.concatenate(kind_list, axis=1).ravel()
    scale = np.concatenate(scales, axis=1).ravel()
    per = len(values) // n
    point = np.repeat(s.points, per)
    slot = np.tile(np.arange(per), n)
    J = np.concatenate(jacs, axis=1).reshape(len(values), -1) if jac else None
    return Rows(values, J, kind, point, scale, slot)


def _clearance_rows(robot: Biped, problem: ClimbProblem, s: Samples, jac: bool):
    """(values (N, 3) or (N, C), Jacobian (N, ., nx)) of the swing tibia against each tread box
    (five points) and against each nosing (the whole segment; points alone can straddle an
    edge)."""
    stairs, m = stairs_of(problem, s), problem.limits.clearance
    q, T = s.q, s.duration
    foot, knee = robot.points_kinematics(("swing_foot", "swing_knee"), q, problem.stance)
    need = required_clearance(problem, s.t, T)
    timed = jac and s.dt_dx is not None
    if timed:  # the phase formulation: t and T depend on x
        d_dt, d_dT = _clearance_rate(problem, s.t, T)
        dneed = (d_dt[:, None] * s.dt_dx + d_dT[:, None] * s.dT_dx[None, :]) / m
    # the tibia points against the treads, all points at once: columns (point, box)
    f = np.asarray(TIBIA_POINTS)[:, None, None]
    n, nf = len(q), len(TIBIA_POINTS)
    pos = foot.position[None] + f * (knee.position - foot.position)[None]  # (P, n, 2)
    d, g = stairs.box_distances(pos)  # (P, n, B), (P, n, B, 2)
    val = ((need[None, :, None] - d) / m).transpose(1, 0, 2).reshape(n, -1)
    val[~s.interior] = -1.0  # inactive at lift-off and touch-down
    dd = None
    if jac:
        jp = foot.jacobian[None] + f[..., None] * (knee.jacobian - foot.jacobian)[None]
        # d d / d q = g . jp per (point, sample, box), written out: 3x einsum's speed here
        dp = g[..., 0, None] * jp[:, :, None, 0, :] + g[..., 1, None] * jp[:, :, None, 1, :]
        dp = dp.transpose(1, 0, 2, 3).reshape(n, nf * d.shape[-1], -1) * (-1.0 / m)
        dd = chain_position(dp, s)
        if timed:
            dd = dd + dneed[:, None, :]
        shift = offset_column(g[..., 0].transpose(1, 0, 2).reshape(n, -1) * (-1.0 / m), s)
        if shift is not None:
            dd = dd + shift
        dd[~s.interior] = 0.0
    out = [(val, dd)]
    if len(stairs.nosings()[0]):
        d, da, db = stairs.nosing_distances(foot.position, knee.position)
        val = (need[:, None] - d) / m
        val[~s.interior] = -1.0
        dd = None
        if jac:
            dq_ = (da @ foot.jacobian + db @ knee.jacobian) * (-1.0 / m)
            dd = chain_position(dq_, s)
            if timed:
                dd = dd + dneed[:, None, :]
            shift = offset_column((da[..., 0] + db[..., 0]) * (-1.0 / m), s)
            if shift is not None:
                dd = dd + shift
            dd[~s.interior] = 0.0
        out.append((val, dd))
    return out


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
