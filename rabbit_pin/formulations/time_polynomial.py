"""The paper's formulation: every q_k(t) a polynomial in time (Bernstein form, fixed ends).

x holds the free Bernstein coefficients (:mod:`rabbit_pin.trajectory`, 5 (n - 1) of them); q,
dq and ddq at any time are affine in x, so the speed and joint-range rows are linear
constraints and the chain rule through the contact inverse dynamics' analytic derivatives gives
exact gradients of everything else. The zero dynamics hold approximately: |tau_v| <= eps at the
samples (mode "bound") or tau_v = 0 at Gauss-Legendre collocation points ("collocation").
``periodic`` adds the transition rows of :mod:`rabbit_pin.transition`, linear in x here.
The cost is J = int_0^T sum u^2 dt by Gauss-Legendre quadrature.
"""

from __future__ import annotations

import numpy as np

from ..energy import cost_nodes
from ..model import Biped, ImpactMap
from ..motion import Dynamics, Samples
from ..problem import ClimbProblem
from ..trajectory import Basis, Parametrization, basis
from ..transition import check_periodic_ends, transition_rows
from .base import Formulation, merge_grid

TIME_BASIS = "bernstein in s = t/T, shape (5, degree+1)"


class TimePolynomial(Formulation):
    """A :class:`ClimbProblem` for one robot with polynomial joint paths in time."""

    affine_kinds = True

    def __init__(self, robot: Biped, problem: ClimbProblem) -> None:
        super().__init__(robot, problem)
        if problem.periodic:
            check_periodic_ends(robot, problem)
        self.param = Parametrization(
            problem.degree, problem.duration, np.array(problem.q_start), np.array(problem.q_end)
        )
        self.size = self.param.size
        T = problem.duration
        self.end = T
        x, w = np.polynomial.legendre.leggauss(cost_nodes(problem))
        self.quad_basis = basis(problem.degree, T, 0.5 * T * (x + 1.0))
        self.quad_weights = 0.5 * T * w
        self._quad_jac = self._sensitivity(self.quad_basis)
        xc, _ = np.polynomial.legendre.leggauss(max(problem.collocation_points, 1))
        self.collocation_basis = basis(problem.degree, T, 0.5 * T * (xc + 1.0))
        bound = ("tau_v",) if problem.zero_dynamics == "bound" else ()
        self.path_kinds = ("torque", "friction", "normal", *bound, "clearance")
        self.set_grid(np.linspace(0.0, T, problem.samples))

    # ---------------------------------------------------------------- grid
    def set_grid(self, points: np.ndarray) -> None:
        self.grid = merge_grid(points, self.problem.duration)
        self.grid_basis = basis(self.problem.degree, self.problem.duration, self.grid)
        self._grid_jac = self._sensitivity(self.grid_basis)

    @property
    def dense_grid(self) -> np.ndarray:
        p = self.problem
        return np.linspace(0.0, p.duration, (p.samples - 1) * p.dense_factor + 1)

    # ---------------------------------------------------------------- motion
    def _sensitivity(self, b: Basis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d(q, dq, ddq)(t_j) / dx, each (N, 5, nx): q_k depends on its own coefficients."""
        n, nf = len(b.t), self.problem.degree - 1
        out = []
        for f in (b.b0, b.b1, b.b2):
            J = np.zeros((n, 5, 5, nf))
            for k in range(5):
                J[:, k, k, :] = f[:, 1:-1]
            out.append(J.reshape(n, 5, 5 * nf))
        return tuple(out)

    def _basis(self, points):
        if points is None:
            return self.grid_basis, self._grid_jac
        b = basis(self.problem.degree, self.problem.duration, points)
        return b, None

    def _at(self, x: np.ndarray, b: Basis, jacs, jac: bool) -> Samples:
        q, dq, ddq = self.param.sample(x, b)
        T = self.problem.duration
        if jac and jacs is None:
            jacs = self._sensitivity(b)
        jq, jdq, jddq = jacs if jac else (None, None, None)
        interior = (b.t > 0.0) & (b.t < T)
        return Samples(b.t, b.t, q, dq, ddq, T, interior, jq, jdq, jddq)

    def samples(self, x, points=None, jac=False) -> Samples:
        b, jacs = self._basis(points)
        return self._at(x, b, jacs, jac)

    def quadrature(self, x, jac=False):
        return self._at(x, self.quad_basis, self._quad_jac, jac), self.quad_weights, None

    def motion(self, x: np.ndarray, points: np.ndarray) -> Samples:
        s = self.samples(x, points)
        p = self.problem
        if points[0] == 0.0 and points[-1] == p.duration:
            s.q[0], s.q[-1] = np.array(p.q_start), np.array(p.q_end)  # exact ends (Bernstein)
        return s

    def affine_motion(self, points):
        b, jacs = self._basis(points)
        if jacs is None:
            jacs = self._sensitivity(b)
        c = self.param.coefficients(np.zeros(self.size))  # the ends only: the motion at x = 0
        dq0 = np.column_stack([b.b1 @ c[k] for k in range(5)])
        return b.t, b.b0 @ c.T, dq0, jacs[0], jacs[1]

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        return self.param.coefficients(x)

    def straight_line(self) -> np.ndarray:
        return self.param.straight_line()

    def decision(self, coefficients: np.ndarray) -> np.ndarray:
        return self.param.decision(coefficients)

    def info(self, x: np.ndarray) -> dict:
        return {"quadrature": f"Gauss-Legendre, {cost_nodes(self.problem)} nodes"}

    basis_description = TIME_BASIS

    # ---------------------------------------------------------------- step rows
    def _end_velocity(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """dq(t) at x = 0 and d dq(t) / dx."""
        b = basis(self.problem.degree, self.problem.duration, np.array([t]))
        return self.param.sample(np.zeros(self.size), b)[1][0], self._sensitivity(b)[1][0]

    def _transition(self):
        p = self.problem
        imp = ImpactMap.at(self.robot, np.array(p.q_end), p.stance)
        (d0, D0), (dT, DT) = self._end_velocity(0.0), self._end_velocity(p.duration)
        return transition_rows(imp, p, self.robot.total_mass, d0, dT, D0, DT)

    def linear_equalities(self):
        if not self.problem.periodic:
            return None
        tr = self._transition()
        return tr.eq_jacobian, -tr.eq_values

    def linear_inequalities(self):
        if not self.problem.periodic:
            return None
        tr = self._transition()
        return tr.jacobian, -tr.values

    def has_equalities(self) -> bool:
        return self.problem.zero_dynamics == "collocation"

    def equalities(self, x, jac=True):
        """tau_v at the collocation points (mode "collocation")."""
        if self.problem.zero_dynamics != "collocation":
            return None
        b = self.collocation_basis
        s = self._at(x, b, None, jac)
        dyn = Dynamics.along(self.robot, self.problem.stance, s, jac)
        return dyn.idd.tau_v, dyn.dtau_dx[:, 0] if jac else None
