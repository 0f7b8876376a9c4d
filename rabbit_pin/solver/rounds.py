"""The rounds of one solve: optimizer runs on a growing grid, and trust-constr's certificate
of an SLSQP optimum (see :mod:`rabbit_pin.solver.driver` for the strategy)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..formulations import Formulation
from ..limits import BOUNDARY_KINDS, Rows, near_rows
from ..solution import FEASIBILITY_TOL
from .adapters import CERTIFIERS, RoundSetup, run_round
from .dense import DenseCheck, dense_check
from .starts import torque_unit

#: After a round that left a kind of limit violated on the dense grid by v (normalized), the
#: sampled rows of that kind are enforced ROUND_MARGIN + v inside their limit, so the smooth
#: overshoot between samples stays inside it.
ROUND_MARGIN = 1e-3
#: Rounds before this one only add the violated points (exchange); from it on, margins as well.
MARGIN_FROM_ROUND = 2
#: At most this many violated dense points join the grid per round (the worst first).
MAX_ADDED_POINTS = 80
#: Dense-grid exchanges of a trust-constr certification that converged between samples only.
CERTIFY_EXCHANGES = 3


class Rounds:
    """The rounds of one solve: optimizer runs on a growing grid, see the module docstring."""

    def __init__(self, form: Formulation, solver, derivatives, maxiter, progress) -> None:
        self.form, self.solver, self.derivatives = form, solver, derivatives
        self.maxiter, self.progress = maxiter, progress
        self.history: list[dict] = []
        self.records: list[dict] = []
        self.iterations, self.nfev, self.njev = 0, 0, 0
        self.status, self.message, self.converged = -1, "not started", False
        self.kept: set = set()  # rows that joined a round stay in the later ones
        self.margins: dict[str, float] = {}  # kind -> normalized tightening of its rows
        self.certified_early = False  # the certificate ran while other starts were solving

    def rounds(self, x: np.ndarray, max_rounds: int) -> np.ndarray:
        """The rounds from x (see the module docstring)."""
        form = self.form
        for rnd in range(max_rounds):
            result, info, self.converged = run_round(self._setup(x, rnd))
            x = result.x
            self.iterations += int(getattr(result, "nit", 0) or getattr(result, "niter", 0))
            self.nfev += info["nfev"]
            self.njev += info["njev"]
            self.status, self.message = int(result.status), str(result.message)
            check = dense_check(form, x, FEASIBILITY_TOL)
            info.update(
                round=rnd,
                dense_violation=check.worst,
                added_times=len(check.bad_points),
                margins=self.margins,
            )
            self.records.append(info)
            if check.worst <= FEASIBILITY_TOL and self.converged:
                break
            if not self.converged:
                break
            self._tighten(check, rnd)
            order = np.argsort([-check.worst_at(p) for p in check.bad_points])
            form.set_grid(np.concatenate((form.grid, check.bad_points[order[:MAX_ADDED_POINTS]])))
        return x

    def adopt(self, other: Rounds) -> None:
        """Take over another run's counts, records and verdict (a finder before a certifier)."""
        self.iterations, self.nfev, self.njev = other.iterations, other.nfev, other.njev
        self.records, self.history = list(other.records), list(other.history)
        self.status, self.message, self.converged = other.status, other.message, other.converged

    def certify(self, x: np.ndarray, max_rounds: int = 6) -> np.ndarray:
        """trust-constr from x, an SLSQP optimum feasible on the dense grid, on its grid: the
        reported optimum is the one trust-constr converged to (and feasible on the dense grid).
        Tries :data:`~rabbit_pin.solver.adapters.CERTIFY` options, then the more forgiving
        ``CERTIFY_FALLBACK``; if neither converges, trust-constr's usual rounds start from x
        (slower, but they converged from far worse starts), and the verdict is theirs."""
        start_grid = self.form.grid
        found = self._found(x)
        certified, tried = self.certificate(x)
        if certified is not None:
            return certified
        self.form.set_grid(start_grid)
        x = self.rounds(x, max_rounds)
        self.message = (
            f"{CERTIFIERS[self.solver][1]}'s rounds from {found}, after its certificate failed ("
            + "; ".join(tried)
            + f"): {self.message}"
        )
        return x

    def _found(self, x: np.ndarray) -> str:
        return f"SLSQP's optimum J = {self.form.cost(x):.6g} ({self.message})"

    def certificate(self, x: np.ndarray) -> tuple[np.ndarray | None, list[str]]:
        """:meth:`certify`'s attempts alone: (the certified x, or None if none converged
        feasible, and what each failed attempt reported). On None the grid is the one
        of the last attempt."""
        found = self._found(x)
        tried = []
        start_grid = self.form.grid
        # the trust-region SQP's certificate, then trust-constr's (stalled SQP certificates of
        # free-posture atlas points, e.g. rise 0.25 m at T = 0.8 s, are certified by it)
        chain = [self.solver] + (["trust-constr"] if self.solver == "sqp" else [])
        for solver, options in ((s, o) for s in chain for o in CERTIFIERS[s][0]):
            name = CERTIFIERS[solver][1]
            x_try = x
            self.form.set_grid(start_grid)
            for _ in range(CERTIFY_EXCHANGES):  # converged but violated between samples
                result, converged, check = self._certify_once(x_try, options, solver)
                if converged and check.worst <= FEASIBILITY_TOL:
                    self.status, self.converged = int(result.status), True
                    J0, J = self.form.cost(x), self.form.cost(result.x)
                    what = (
                        f"certified {found}"
                        if abs(J - J0) <= 1e-6 * max(abs(J0), 1.0)
                        else f"started at {found}, converged to J = {J:.6g}"
                    )
                    self.message = f"{name} {what}: {result.message}"
                    return result.x, tried
                if not converged:
                    break
                self.form.set_grid(np.concatenate((self.form.grid, check.bad_points)))
                x_try = result.x
            tried.append(
                f"{name}: {result.message} after {result.nit} iterations"
                + ("" if not converged else f", violated on the dense grid by {check.worst:.2g}")
            )
        return None, tried

    def _certify_once(self, x: np.ndarray, options: dict, solver: str):
        setup = self._setup(x, len(self.records))
        setup.solver, setup.options = solver, dict(options)
        setup.maxiter = min(self.maxiter, options["maxiter"])
        result, info, converged = run_round(setup)
        check = dense_check(self.form, result.x, FEASIBILITY_TOL)
        info.update(
            round=len(self.records),
            dense_violation=check.worst,
            certify=True,
            added_times=len(check.bad_points),
            margins={},
        )
        self.records.append(info)
        self.iterations += int(result.nit)
        self.nfev += info["nfev"]
        self.njev += info["njev"]
        return result, converged, check

    def _tighten(self, check: DenseCheck, rnd: int) -> None:
        self.margins = dict(self.margins)  # each round's info keeps the margins it ran with
        for r in (check.rows, check.linear) if rnd >= MARGIN_FROM_ROUND - 1 else ():
            for kind in np.unique(r.kind):
                v = float(r.values[r.kind == kind].max())
                if v > FEASIBILITY_TOL:
                    k = str(kind)
                    self.margins[k] = max(self.margins.get(k, 0.0), ROUND_MARGIN + v)

    def _fade(self, rows: Rows) -> np.ndarray:
        """Per-row tightening (normalized) for a round, see ``ROUND_MARGIN``."""
        m = np.array([self.margins.get(k, 0.0) for k in rows.kind])
        form = self.form
        end = form.end
        ramp = form.problem.limits.clearance_ramp * end
        fade = np.clip(np.minimum(rows.point, end - rows.point) / ramp, 0.0, 1.0)
        return m * np.where(np.isin(rows.kind, BOUNDARY_KINDS), fade, 1.0)

    def _setup(self, x: np.ndarray, rnd: int) -> RoundSetup:
        form = self.form
        rows = form.path_rows(x, jac=False)
        G, h, lin_info = form.linear_path_rows()
        mask, lmask = near_rows(form, rows, G @ x - h, lin_info, self.kept)
        return RoundSetup(
            form=form,
            x=x,
            solver=self.solver,
            fd=self.derivatives == "fd",
            maxiter=self.maxiter,
            mask=mask,
            margin=self._fade(rows.select(mask)),
            G=G[lmask],
            h=(h - self._fade(lin_info))[lmask],
            cost_unit=torque_unit(form) ** 2,
            record=self._recorder(rnd),
        )

    def _recorder(self, rnd: int) -> Callable:
        count = {"n": 0}

        def record(x, violation, cost=None):
            count["n"] += 1
            cost = self.form.cost(x) if cost is None else float(cost)
            entry = {"round": rnd, "iteration": count["n"], "cost": cost, "violation": violation}
            self.history.append(entry)
            if self.progress is not None:
                self.progress(entry)

        return record
