"""The dense-grid check of a motion: every path row on the formulation's dense grid, the worst
violation, and where the optimizer's grid should gain points (the row exchange of
:mod:`rabbit_pin.solver.starts` and :mod:`rabbit_pin.solver.rounds`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..limits import Rows

#: A dense-grid point is added to the optimizer's grid when a row there exceeds this
#: fraction of the feasibility tolerance.
EXCHANGE_FRACTION = 0.1


@dataclass(frozen=True)
class DenseCheck:
    """Every path row of a motion on the dense grid: the worst violation and where.

    Attributes
    ----------
    worst : float
        The largest normalized row value (> 0: violated).
    bad_points : (K,) array
        Sorted unique grid points where a row exceeds ``EXCHANGE_FRACTION * tol``.
    rows, linear : Rows
        The nonlinear and the linear (affine) rows there.
    grid : (M,) array
        The dense grid (sorted).
    """

    worst: float
    bad_points: np.ndarray
    rows: Rows
    linear: Rows
    grid: np.ndarray

    def worst_at(self, point: float) -> float:
        a = self.rows.values[self.rows.point == point]
        b = self.linear.values[self.linear.point == point]
        return float(max(a.max(initial=-np.inf), b.max(initial=-np.inf)))

    def run_points(self) -> np.ndarray:
        """Three points of each run of consecutive bad points of the dense grid: its first,
        its last and its worst (sorted, unique). A violation between samples spans a run;
        these bracket it and hold its peak, a few points in place of the whole run."""
        worst = np.full(len(self.grid), -np.inf)
        for rows in (self.rows, self.linear):
            np.maximum.at(worst, np.searchsorted(self.grid, rows.point), rows.values)
        bad = np.isin(self.grid, self.bad_points)
        edges = np.diff(np.concatenate(([0], bad.astype(int), [0])))
        out = []
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            out += [a, b - 1, a + int(np.argmax(worst[a:b]))]
        return self.grid[np.unique(np.array(out, dtype=int))]


def dense_check(form, x: np.ndarray, tol: float) -> DenseCheck:
    """:class:`DenseCheck` of ``form`` (a :class:`~rabbit_pin.formulations.base.Formulation`)
    at x on its dense grid."""
    dense = form.dense_grid
    rows = form.path_rows(x, dense, jac=False)
    lin = form.linear_values(x, dense)
    bad = np.unique(
        np.concatenate(
            (
                rows.point[rows.values > EXCHANGE_FRACTION * tol],
                lin.point[lin.values > EXCHANGE_FRACTION * tol],
            )
        )
    )
    worst = max(float(rows.values.max(initial=-np.inf)), float(lin.values.max(initial=-np.inf)))
    return DenseCheck(worst, bad, rows, lin, np.asarray(dense))
