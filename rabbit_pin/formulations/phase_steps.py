"""The step rows of the exact zero dynamics, a part of :class:`~.phase.PhaseFormulation`: the
duration (an equality, or with ``free_duration`` its bounds), the periodicity through the impact
and the impact's admissibility (:mod:`rabbit_pin.transition`), and with a free posture the free
ends' rows (:mod:`.ends`: the foot placement, the impact map moving with q(T)) and the phase's
range kept above ``MIN_SPAN``.
"""

from __future__ import annotations

import numpy as np

from ..motion import Samples
from ..transition import transition_rows

#: With a free posture, the phase's range theta- - theta+ stays above this [rad].
MIN_SPAN = 0.05


class PhaseStepRows:
    """The equalities and inequalities of a :class:`~.phase.PhaseFormulation` (mixed into it)."""

    def _ends(self, x, jac):
        """The motion at lift-off and touch-down, with d/dx (cached per x: the optimizer asks
        for the equalities, the inequalities and their Jacobians at the same point)."""
        hit = self._ends_cache
        if hit is None or not np.array_equal(hit[0], x):
            hit = (np.array(x, dtype=float, copy=True), self.samples(x, np.array([0.0, 1.0]), True))
            self._ends_cache = hit
        return hit[1]

    def has_equalities(self) -> bool:
        p = self.problem
        return p.free_duration is None or p.free_posture or p.periodic

    def has_inequalities(self) -> bool:
        return self.impact is not None or self.ends is not None

    def equalities(self, x, jac=True):
        """T - duration [s] (T fixed), (periodic) dq(0) - impact(q(T), dq(T)).dq [rad/s], and
        with a free posture the foot placement's (:mod:`.ends`)."""
        e = self._ends(x, jac)
        vals, jacs = [], []
        if self.problem.free_duration is None:
            vals.append(np.array([e.duration - self.problem.duration]))
            jacs.append(e.dT_dx[None, :] if jac else None)
        if self.impact is not None:
            tr = self._transition(e, jac)
            vals.append(tr.eq_values)
            jacs.append(tr.eq_jacobian)
        if self._moving():
            (v, J), _ = self._end_rows(x)
            vals.append(v)
            jacs.append(J)
        return np.concatenate(vals), (np.vstack(jacs) if jac else None)

    def inequalities(self, x, jac=True):
        """The impact's rows (periodic), and with free ends the foot's place on its tread, T
        within ``free_duration`` and the phase's range above ``MIN_SPAN``."""
        if self.impact is None and self.ends is None:
            return None
        vals, jacs = [], []
        if self.impact is not None:
            tr = self._transition(self._ends(x, jac), jac)
            vals.append(tr.values)
            jacs.append(tr.jacobian)
        if self._moving():
            _, (v, J) = self._end_rows(x)
            _, span, dspan = self.phase_range(x)
            vals += [v, np.array([MIN_SPAN - span])]
            jacs += [J, -dspan[None, :]]
        if self.problem.free_duration is not None:
            e, (lo, hi) = self._ends(x, jac), self.problem.free_duration
            vals.append(np.array([lo - e.duration, e.duration - hi]) / hi)
            jacs.append(np.vstack((-e.dT_dx, e.dT_dx)) / hi if jac else None)
        return np.concatenate(vals), (np.vstack(jacs) if jac else None)

    def _moving(self) -> bool:
        """A free posture: the ends' own rows, and the impact map moving with q(T)."""
        return self.ends is not None and self.problem.free_posture

    def _end_rows(self, x):
        """The free ends' rows (:meth:`Ends.rows`), cached per x."""
        hit = getattr(self, "_end_rows_cache", None)
        if hit is None or not np.array_equal(hit[0], x):
            hit = (np.array(x, dtype=float, copy=True), self.ends.rows(x, self._ends(x, True)))
            self._end_rows_cache = hit
        return hit[1]

    def _transition(self, e: Samples, jac: bool):
        zeros = np.zeros((5, self.size))
        D0, DT = (e.jdq[0], e.jdq[1]) if jac else (zeros, zeros)
        return transition_rows(
            self.impact, self.problem, self.robot.total_mass, e.dq[0], e.dq[1], D0, DT
        )
