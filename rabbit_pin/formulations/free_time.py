"""Polynomials in time with free ends: the boundary postures, the foot offset and the duration
as decision variables (:mod:`.ends`).

q_k(t) = sum_i c_{k,i} b_{i,n}(s), s = t / T, as in :mod:`.time_polynomial`, but the end
coefficients c_{k,0} = q_k(0) and c_{k,n} = q_k(T) are affine functions of x (:class:`~.ends.
Ends`): x = (the interior coefficients, q(0) [, q(T)], the foot offset [, T]). With T fixed the
motion stays affine in x, so the speed and joint-range rows stay linear constraints; with T
free, dq = q_s / T and ddq = q_ss / T^2, so they are nonlinear rows (their local affine model)
and the grid is in the normalized time s in [0, 1]. The cost is J = T int_0^1 sum u^2 ds by
Gauss-Legendre quadrature in s. The foot placement, the periodicity and the impact are the
:mod:`.ends` rows; the body rows keep the body out of the stairs at the free postures.
"""

from __future__ import annotations

import numpy as np

from ..energy import cost_nodes
from ..model import Biped
from ..motion import Dynamics, Samples
from ..postures import boundary_configurations
from ..problem import ClimbProblem
from ..trajectory import basis
from ..transition import check_periodic_ends
from .base import Formulation, merge_grid
from .ends import Ends, free_info
from .time_polynomial import TIME_BASIS

#: The posture rules (hip_back, torso_lean, knee_bend) whose postures start the multi-start of
#: a free posture, in order (each with the bent lines of :func:`~rabbit_pin.solver.starts.
#: bent_starts`): the problem's own posture first, then these.
POSTURE_RULES = ((0.4, 0.1745, 0.0), (0.3, 0.35, 0.0), (0.5, 0.35, 0.2), (0.61, 0.1745, 0.2))


class FreeTimePolynomial(Formulation):
    """A :class:`ClimbProblem` with free ends, polynomial joint paths in time."""

    fixed_ends = False
    multistart_rows = True
    basis_description = TIME_BASIS

    def __init__(self, robot: Biped, problem: ClimbProblem) -> None:
        super().__init__(robot, problem)
        if problem.periodic:
            check_periodic_ends(robot, problem)
        n = problem.degree
        nf = n - 1
        self.ends = Ends.of(robot, problem, 5 * nf)
        self.size = self.ends.size
        self.free_T = problem.free_duration is not None
        self.affine_kinds = not self.free_T
        self.end = 1.0 if self.free_T else problem.duration
        # vec of the Bernstein coefficients: C = G x + g, (5, n + 1, nx) and (5, n + 1)
        G = np.zeros((5, n + 1, self.size))
        for k in range(5):
            G[k, 1:-1, k * nf : (k + 1) * nf] = np.eye(nf)
        G[:, 0], G[:, n] = self.ends.E0, self.ends.ET
        g = np.zeros((5, n + 1))
        g[:, 0], g[:, n] = self.ends.e0, self.ends.eT
        self.G, self.g = G, g
        xg, wg = np.polynomial.legendre.leggauss(cost_nodes(problem))
        self.quad_s, self.quad_ws = 0.5 * (xg + 1.0), 0.5 * wg
        self.quad_weights = problem.duration * self.quad_ws  # at the start's T (the guess)
        bound = ("tau_v",) if problem.zero_dynamics == "bound" else ()
        body = ("body",) if problem.free_posture else ()
        self.path_kinds = ("torque", "friction", "normal", *bound, "clearance", *body)
        xc, _ = np.polynomial.legendre.leggauss(max(problem.collocation_points, 1))
        self.collocation_s = 0.5 * (xc + 1.0)
        self._ends_cache: tuple | None = None
        self._grid_basis: tuple | None = None
        self.set_grid(np.linspace(0.0, self.end, problem.samples))

    # ---------------------------------------------------------------- grid
    def set_grid(self, points: np.ndarray) -> None:
        self.grid = merge_grid(points, self.end)
        self._grid_basis = self._basis(self._phase(self.grid))

    @property
    def dense_grid(self) -> np.ndarray:
        p = self.problem
        return np.linspace(0.0, self.end, (p.samples - 1) * p.dense_factor + 1)

    def _phase(self, points: np.ndarray) -> np.ndarray:
        """s in [0, 1] of grid points (times for a fixed T)."""
        points = np.asarray(points, dtype=float)
        return points if self.free_T else points / self.problem.duration

    def _basis(self, s: np.ndarray) -> tuple:
        """Bernstein values and s-derivatives at s, and their products with G (d/dx)."""
        b = basis(self.problem.degree, 1.0, s)
        return b, tuple(np.einsum("ji,kix->jkx", f, self.G) for f in (b.b0, b.b1, b.b2))

    # ---------------------------------------------------------------- motion
    def coefficients(self, x: np.ndarray) -> np.ndarray:
        return np.einsum("kix,x->ki", self.G, x) + self.g

    def _at(self, x: np.ndarray, points: np.ndarray, s: np.ndarray, cached, jac: bool) -> Samples:
        b, (j0, j1, j2) = self._basis(s) if cached is None else cached
        c = self.coefficients(x).T
        T = self.ends.T(x)
        q, dq, ddq = b.b0 @ c, (b.b1 @ c) / T, (b.b2 @ c) / T**2
        interior = (s > 0.0) & (s < 1.0)
        off = self.ends.foot_offset(x) if self.ends.offset is not None else None
        if not jac:
            return Samples(points, s * T, q, dq, ddq, T, interior, foot_offset=off)
        jq, jdq, jddq = j0, j1 / T, j2 / T**2
        dt_dx = dT_dx = None
        if self.free_T:
            eT = self.ends.unit(self.ends.duration)
            jdq = jdq - (dq / T)[:, :, None] * eT
            jddq = jddq - (2.0 * ddq / T)[:, :, None] * eT
            dt_dx, dT_dx = np.outer(s, eT), eT
        return Samples(
            points, s * T, q, dq, ddq, T, interior, jq, jdq, jddq, dt_dx, dT_dx,
            off, self.ends.unit(self.ends.offset),
        )  # fmt: skip

    def samples(self, x, points=None, jac=False) -> Samples:
        if points is None:
            return self._at(x, self.grid, self._phase(self.grid), self._grid_basis, jac)
        points = np.asarray(points, dtype=float)
        return self._at(x, points, self._phase(points), None, jac)

    def quadrature(self, x, jac=False):
        s = self._at(x, self.quad_s * self.end, self.quad_s, self._quad_cache(), jac)
        T = self.ends.T(x)
        dw = np.outer(self.quad_ws, self.ends.unit(self.ends.duration)) if self.free_T else None
        return s, T * self.quad_ws, dw

    def _quad_cache(self):
        if not hasattr(self, "_quad_basis"):
            self._quad_basis = self._basis(self.quad_s)
        return self._quad_basis

    def motion(self, x: np.ndarray, points: np.ndarray) -> Samples:
        s = self.samples(x, points)
        if points[0] == 0.0 and points[-1] == self.end:  # exact ends (Bernstein)
            s.q[0], s.q[-1] = self.ends.q_start(x), self.ends.q_end(x)
        return s

    def affine_motion(self, points):
        if self.free_T:
            raise NotImplementedError("with a free duration the motion is not affine in x")
        pts = self.grid if points is None else np.asarray(points, dtype=float)
        b, (j0, j1, _) = self._grid_basis if points is None else self._basis(self._phase(pts))
        T = self.problem.duration
        return pts, b.b0 @ self.g.T, (b.b1 @ self.g.T) / T, j0, j1 / T

    # ---------------------------------------------------------------- starts
    def straight_line(self) -> np.ndarray:
        """x of the straight line between the problem's postures, its offset and T."""
        return self.posture_start(np.array(self.problem.q_start), np.array(self.problem.q_end))

    def posture_start(self, q0: np.ndarray, qT: np.ndarray) -> np.ndarray:
        """x of the straight line from q0 to qT (qT = relabel(q0) for a periodic step)."""
        x = np.concatenate((np.zeros(self.ends.path), self.ends.initial()))
        x = self.ends.with_posture(x, q0, qT)
        q0, qT = self.ends.q_start(x), self.ends.q_end(x)
        s = np.arange(1, self.problem.degree) / self.problem.degree
        x[: self.ends.path] = (q0[:, None] + (qT - q0)[:, None] * s).ravel()
        return x

    def posture_starts(self) -> list[np.ndarray]:
        """The straight lines of the problem's posture and of each of :data:`POSTURE_RULES`
        that the robot can stand in on these stairs (joint ranges, body outside the stairs)."""
        from ..errors import InvalidArgumentError

        out = [self.straight_line()]
        if not self.problem.free_posture:
            return out
        p = self.problem
        seen = [np.array(p.q_start)]
        for hip_back, lean, bend in POSTURE_RULES:
            try:
                q0, qT = boundary_configurations(
                    self.robot, p.stairs, lean, hip_back, bend, p.stance
                )
                p.with_(q_start=q0, q_end=qT).check_boundary(self.robot)
            except InvalidArgumentError:
                continue
            known = any(np.abs(np.array(q0) - q).max() < 1e-9 for q in seen)
            if self._in_ranges(q0) and self._in_ranges(qT) and not known:
                seen.append(np.array(q0))
                out.append(self.posture_start(np.array(q0), np.array(qT)))
        return out

    def _in_ranges(self, q) -> bool:
        q = np.asarray(q)
        return all(lo <= row @ q + off <= hi for row, off, lo, hi, _ in self.ranges)

    def decision(self, coefficients: np.ndarray) -> np.ndarray:
        """x from Bernstein coefficients (5, n+1): their interior and end postures, the
        problem's offset and T."""
        c = np.asarray(coefficients, dtype=float)
        x = self.posture_start(c[:, 0], c[:, -1])
        x[: self.ends.path] = c[:, 1:-1].ravel()
        return x

    def warm_start(self, solution) -> np.ndarray:
        """x of a neighbouring solution: its coefficients and postures, its foot offset and T
        (each kept within this problem's bounds)."""
        x = super().warm_start(solution)
        p, e = self.problem, self.ends
        if e.offset is not None:
            half = 0.5 * p.stairs.tread - p.foot_margin
            x[e.offset] = float(np.clip(solution.problem.stairs.foot_offset, -half, half))
        if e.duration is not None:
            x[e.duration] = float(np.clip(solution.problem.duration, *p.free_duration))
        return x

    # ---------------------------------------------------------------- step rows
    def _end_rows(self, x: np.ndarray):
        hit = self._ends_cache
        if hit is None or not np.array_equal(hit[0], x):
            e = self.samples(x, np.array([0.0, self.end]), jac=True)
            hit = (np.array(x, dtype=float, copy=True), self.ends.rows(x, e, True))
            self._ends_cache = hit
        return hit[1]

    def linear_inequalities(self):
        return self.ends.linear_inequalities()

    def has_equalities(self) -> bool:
        p = self.problem
        return p.free_posture or p.periodic or p.zero_dynamics == "collocation"

    def has_inequalities(self) -> bool:
        return self.problem.periodic or self.problem.free_posture

    def equalities(self, x, jac=True):
        (v, J), _ = self._end_rows(x)
        if self.problem.zero_dynamics == "collocation":
            s = self._at(x, self.collocation_s * self.end, self.collocation_s, None, jac)
            dyn = Dynamics.along(self.robot, self.problem.stance, s, jac)
            v = np.concatenate((v, dyn.idd.tau_v))
            J = np.vstack((J, dyn.dtau_dx[:, 0])) if jac else None
        return v, (J if jac else None)

    def inequalities(self, x, jac=True):
        _, (v, J) = self._end_rows(x)
        return v, (J if jac else None)

    # ---------------------------------------------------------------- reporting
    def solved_problem(self, x: np.ndarray) -> ClimbProblem:
        return self.ends.solved_problem(x)

    def info(self, x: np.ndarray) -> dict:
        return {
            "quadrature": f"Gauss-Legendre, {cost_nodes(self.problem)} nodes",
            "free": free_info(self.solved_problem(x), self.ends, x),
        }
