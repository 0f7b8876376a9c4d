"""Free ends: the boundary postures, the stance foot's place on its tread and the duration as
decision variables (``ClimbProblem(free_posture=True)``, ``free_duration=(lo, hi)``).

A formulation with free ends appends these variables to its path variables (:class:`Ends`
says where they sit in x):

* **posture**: q(0) (5 angles). A periodic step's touch-down posture is tied to it, q(T) =
  relabel(q(0)) (affine in q(0): the legs swap roles), so the step repeats in q by
  construction; a step that does not repeat has q(T) as 5 more variables.
* **foot offset** (with a free posture): where the stance foot stands on its tread,
  ``stairs.foot_offset`` [m] (the next foot stands at the same offset on the next tread),
  within ``tread / 2 - foot_margin`` of the tread's middle.
* **duration** T [s], within ``free_duration``.

Their rows (:meth:`Ends.rows`), shared by every formulation:

* the swing foot on its tread: periodic, at (w, h) exactly at touch-down (2 equalities;
  lift-off, the relabeled posture, then has the old stance foot at (-w, -h)); otherwise at
  height -h at lift-off and +h at touch-down (2 equalities) and within its tread, ``foot_margin``
  from the nosing and the riser (4 inequalities), the treads moved by the foot offset;
* periodic: dq(0) = impact(q(T), dq(T)).dq with the impulse into the tread and inside the
  friction cone and the old stance foot lifting off (:mod:`rabbit_pin.transition`), now with
  the impact map moving with q(T): its derivatives in q(T) are analytic
  (:func:`~rabbit_pin.model.impact.impact_jacobian`);
* the bounds of the foot offset and of T, as linear inequalities.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..model import Biped
from ..model.impact import impact_jacobian
from ..motion import Samples
from ..problem import ClimbProblem
from ..transition import moving_transition_rows

#: Kinds of the foot-placement rows (equalities, then the inequalities of a step that does not
#: repeat), in order.
FOOT_EQ_KINDS = ("foot_z_start", "foot_z_end")
FOOT_KINDS = ("foot_start_back", "foot_start_front", "foot_end_back", "foot_end_front")


def relabel_map(robot: Biped, stance: str) -> tuple[np.ndarray, np.ndarray]:
    """(R, r) with relabel(q) = R q + r for ``stance`` (exact: the map is affine)."""
    r = robot.relabel(np.zeros(5), stance)
    R = np.column_stack([robot.relabel(e, stance) - r for e in np.eye(5)])
    return R, r


@dataclass(frozen=True)
class Ends:
    """Where a formulation's free end variables sit in x, and their rows.

    Attributes
    ----------
    path : int
        The path variables, x[:path].
    size : int
        len(x).
    posture : slice or None
        q(0), then (a step that does not repeat) q(T).
    offset, duration : int or None
        The index of the foot offset [m] and of T [s].
    E0, e0, ET, eT : arrays
        q(0) = E0 x + e0 and q(T) = ET x + eT, (5, size) and (5,).
    """

    robot: Biped
    problem: ClimbProblem
    path: int
    size: int
    posture: slice | None
    offset: int | None
    duration: int | None
    E0: np.ndarray
    e0: np.ndarray
    ET: np.ndarray
    eT: np.ndarray

    @classmethod
    def of(cls, robot: Biped, problem: ClimbProblem, path: int, timed: bool = True) -> Ends:
        """The free ends of ``problem`` after ``path`` path variables (``timed``: T is one of
        them when free; not for a formulation whose duration follows from x otherwise)."""
        p, k = problem, path
        E0, ET = np.zeros((5, 0)), np.zeros((5, 0))
        e0, eT = np.array(p.q_start), np.array(p.q_end)
        posture = offset = duration = None
        if p.free_posture:
            width = 5 if p.periodic else 10
            posture = slice(k, k + width)
            k += width
            offset = k
            k += 1
        if p.free_duration is not None and timed:
            duration = k
            k += 1
        E0, ET = np.zeros((5, k)), np.zeros((5, k))
        if posture is not None:
            E0[:, posture.start : posture.start + 5] = np.eye(5)
            e0 = np.zeros(5)
            if p.periodic:
                R, eT = relabel_map(robot, p.stance)
                ET[:, posture.start : posture.start + 5] = R
            else:
                ET[:, posture.start + 5 : posture.stop] = np.eye(5)
                eT = np.zeros(5)
        return cls(robot, p, path, k, posture, offset, duration, E0, e0, ET, eT)

    # ---------------------------------------------------------------- values
    def initial(self) -> np.ndarray:
        """The end variables' start values, from the problem (its postures, offset, T)."""
        p = self.problem
        out = []
        if self.posture is not None:
            out += list(p.q_start) + ([] if p.periodic else list(p.q_end))
            out.append(p.stairs.foot_offset)
        if self.duration is not None:  # the start inside the range
            out.append(min(max(p.duration, p.free_duration[0]), p.free_duration[1]))
        return np.array(out, dtype=float)

    def with_posture(self, x: np.ndarray, q0: np.ndarray, qT: np.ndarray) -> np.ndarray:
        """x with its posture variables set to the postures q0, qT (qT is ignored for a periodic
        step: it follows from q0)."""
        x = np.array(x, dtype=float, copy=True)
        if self.posture is not None:
            x[self.posture.start : self.posture.start + 5] = q0
            if not self.problem.periodic:
                x[self.posture.start + 5 : self.posture.stop] = qT
        return x

    def q_start(self, x: np.ndarray) -> np.ndarray:
        return self.E0 @ x + self.e0

    def q_end(self, x: np.ndarray) -> np.ndarray:
        return self.ET @ x + self.eT

    def foot_offset(self, x: np.ndarray) -> float:
        return float(x[self.offset]) if self.offset is not None else self.problem.stairs.foot_offset

    def T(self, x: np.ndarray) -> float:
        return float(x[self.duration]) if self.duration is not None else self.problem.duration

    def unit(self, index: int | None) -> np.ndarray | None:
        """e_index (size,), or None for a variable that is not there."""
        if index is None:
            return None
        e = np.zeros(self.size)
        e[index] = 1.0
        return e

    def solved_problem(self, x: np.ndarray) -> ClimbProblem:
        """The problem with the end variables at x: its postures, offset and T."""
        p = self.problem
        if self.posture is None and self.duration is None:
            return p
        return p.with_(
            q_start=tuple(self.q_start(x)),
            q_end=tuple(self.q_end(x)),
            stairs=replace(p.stairs, foot_offset=self.foot_offset(x)),
            duration=self.T(x),
        )

    # ---------------------------------------------------------------- rows
    def linear_inequalities(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The bounds of the foot offset and of T as G x <= h (normalized), or None."""
        p = self.problem
        G, h = [], []
        if self.offset is not None:
            half = 0.5 * p.stairs.tread - p.foot_margin
            scale = 0.5 * p.stairs.tread
            for sign in (1.0, -1.0):  # |offset| <= half
                G.append(sign * self.unit(self.offset) / scale)
                h.append(half / scale)
        if self.duration is not None:
            lo, hi = p.free_duration
            G += [self.unit(self.duration) / hi, -self.unit(self.duration) / hi]
            h += [1.0, -lo / hi]  # T / hi <= 1 and -T / hi <= -lo / hi
        return (np.array(G), np.array(h)) if G else None

    def rows(self, x: np.ndarray, e: Samples, jac: bool = True):
        """The equalities and inequalities of the free ends at x: ((values, Jacobian), (values,
        Jacobian)); ``e`` is the motion at lift-off and touch-down (two samples, with their
        sensitivities when ``jac``). Equalities: the foot placement's, then (periodic) the
        periodicity's; inequalities: the foot's place on its tread (a step that does not
        repeat), then (periodic) the impact's."""
        p, robot = self.problem, self.robot
        eq, eqj, ineq, ineqj = [], [], [], []
        if self.posture is not None:
            (ve, je), (vi, ji) = self._foot_rows(x)
            eq.append(ve)
            eqj.append(je)
            ineq.append(vi)
            ineqj.append(ji)
        if p.periodic:
            imp = impact_jacobian(robot, e.q[1], e.dq[1], p.stance)
            tr = moving_transition_rows(imp, p, robot.total_mass, e, jac)
            eq.append(tr.eq_values)
            eqj.append(tr.eq_jacobian)
            ineq.append(tr.values)
            ineqj.append(tr.jacobian)
        n = self.size

        def stack(vals, jacs):
            if not vals:
                return np.zeros(0), np.zeros((0, n))
            return np.concatenate(vals), (np.vstack(jacs) if jac else None)

        return stack(eq, eqj), stack(ineq, ineqj)

    def _foot_rows(self, x: np.ndarray):
        """The swing foot on its treads: (equalities, inequalities), each (values, Jacobian);
        the inequalities normalized by the tread."""
        p, robot = self.problem, self.robot
        w, h = p.stairs.tread, p.stairs.rise
        q = np.vstack((self.q_start(x), self.q_end(x)))
        (foot,) = robot.points_kinematics(("swing_foot",), q, p.stance)
        J0, JT = foot.jacobian[0] @ self.E0, foot.jacobian[1] @ self.ET  # (2, nx)
        if p.periodic:  # touch-down at (w, h): lift-off then follows from the relabeling
            none = (np.zeros(0), np.zeros((0, self.size)))
            return (foot.position[1] - np.array([w, h]), JT), none
        eq = np.array([foot.position[0, 1] + h, foot.position[1, 1] - h])
        eq_j = np.vstack((J0[1], JT[1]))
        # x + offset (from the stance tread's middle) within its tread, foot_margin inside
        m = p.foot_margin
        e_off = self.unit(self.offset)
        off = self.foot_offset(x)
        xs, xe = foot.position[0, 0] + off, foot.position[1, 0] + off
        vals = np.array(
            [(-1.5 * w + m) - xs, xs - (-0.5 * w - m), (0.5 * w + m) - xe, xe - (1.5 * w - m)]
        )
        js = J0[0] + e_off
        je = JT[0] + e_off
        return (eq, eq_j), (vals / w, np.vstack((-js, js, -je, je)) / w)


def free_info(solved: ClimbProblem, ends: Ends, x: np.ndarray) -> dict:
    """What a Solution records of its free ends: what was free, the foot offset, T and whether
    T ended on a bound of ``free_duration``."""
    p, T = ends.problem, solved.duration
    out = {"posture": p.free_posture, "duration": T}
    if p.free_posture:
        out["foot_offset"] = solved.stairs.foot_offset
    if p.free_duration is not None:
        lo, hi = p.free_duration
        tol = 1e-6 * hi
        out["duration_bounds"] = [lo, hi]
        out["duration_on_bound"] = "lower" if T <= lo + tol else "upper" if T >= hi - tol else None
    return out


__all__ = ["FOOT_EQ_KINDS", "FOOT_KINDS", "Ends", "free_info", "relabel_map"]
