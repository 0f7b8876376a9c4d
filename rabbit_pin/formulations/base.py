"""The formulation protocol: what the driver (:func:`rabbit_pin.solver.solve`) needs of a
transcription of a :class:`~rabbit_pin.problem.ClimbProblem`.

A formulation maps a decision vector x to the step's motion (:class:`~rabbit_pin.motion.
Samples` at any grid points, with d/dx), and from there, in this base class and shared by every
formulation, to the cost J = int sum u^2 dt (or an energy cost, :mod:`.energy_cost`) with its
gradient and Gauss-Newton Hessian and to the path rows of the limit table
(:mod:`rabbit_pin.limits`). A formulation adds its own step rows (linear or nonlinear
equalities and inequalities, e.g. periodicity) and says which path kinds are affine in x (the
driver then passes them as linear constraints).

Build one (cheap) to inspect a problem at any x without running the optimizer.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from ..limits import Rows, affine_rows, empty_rows, joint_ranges, path_rows
from ..model import Biped
from ..motion import Dynamics, Samples, chain
from ..problem import ClimbProblem
from .energy_cost import EnergyCost

#: Path-row kinds with their Jacobian from the dynamics (the rest are affine in q, dq).
DYNAMIC_KINDS = ("torque", "friction", "normal", "tau_v", "clearance")


#: Grid points at most this far apart [s or phase] are one point (a dense time equal to a uniform
#: one up to an ulp is not a second row), and a point this close to an end is that end.
GRID_TOL = 1e-12


def merge_grid(points: np.ndarray, end: float) -> np.ndarray:
    """Sorted grid points in [0, end] without near-duplicates (:data:`GRID_TOL`), the ends
    exact: rounding the points instead moved an end T = 0.6000000000000001 to 0.6, which left
    the touch-down rows (fixed by the boundary posture) in the problem as an interior point,
    and trust-constr's multipliers diverged on them."""
    p = np.sort(np.asarray(points, dtype=float).ravel())
    p = np.where(np.abs(p) <= GRID_TOL, 0.0, np.where(np.abs(p - end) <= GRID_TOL, end, p))
    keep = np.concatenate(([True], np.diff(p) > GRID_TOL)) if len(p) else np.zeros(0, bool)
    return p[keep]


class Formulation(ABC):
    """A transcription of one step: decision vector x -> motion, cost, rows.

    Attributes
    ----------
    robot, problem
    size : int
        Length of x.
    grid : (N,) array
        Where the path rows are enforced now (:meth:`set_grid` changes it).
    dense_grid : (M,) array
        Where the solution is checked (``problem.dense_factor`` times finer).
    end : float
        The last grid point (T for time grids, 1 for phase grids).
    path_kinds : tuple of str
        The path-row kinds evaluated as nonlinear rows.
    affine_kinds : bool
        True if the speed and joint-range rows are affine in x (linear constraints).
    scaled_rounds : bool
        Whether the SLSQP rounds work in the cost's Gauss-Newton-scaled variables
        (:func:`~rabbit_pin.solver.sqp.scaling`): they start near the optimum (a fitted
        seed), where the scaled BFGS model converges in fewer iterations.
    fixed_ends : bool
        The boundary postures are fixed (not decision variables): the rows they fix
        (clearance and joint range at lift-off and touch-down) are left out of the optimizer.
    multistart_rows : bool
        The multi-start's local solve carries the formulation's nonlinear step rows (its
        equalities and inequalities); otherwise a formulation with nonlinear equalities is
        solved by the rounds from one start.
    """

    size: int
    grid: np.ndarray
    end: float
    path_kinds: tuple[str, ...]
    affine_kinds: bool
    scaled_rounds: bool = False
    fixed_ends: bool = True
    multistart_rows: bool = False

    def __init__(self, robot: Biped, problem: ClimbProblem) -> None:
        problem.check_boundary(robot)
        self.robot, self.problem = robot, problem
        self.weight = robot.total_mass * 9.81
        self.ranges = joint_ranges(robot, problem)
        self._cost_cache: tuple | None = None  # x, u, du/dx, w, dw/dx
        self._value_cache: tuple | None = None  # x, J
        self._linear_rows: tuple | None = None  # grid, (G, h, info) at that grid
        #: the energy cost, if ``problem.cost`` is one (:mod:`.energy_cost`)
        self.energy = None if problem.cost == "torque" else EnergyCost(self)

    # ---------------------------------------------------------------- what a formulation is
    @abstractmethod
    def samples(self, x: np.ndarray, points: np.ndarray | None = None, jac: bool = False):
        """The motion at ``points`` (default :attr:`grid`) as :class:`Samples`."""

    @abstractmethod
    def quadrature(self, x: np.ndarray, jac: bool = False):
        """(Samples at the cost nodes, weights w (n,) [s], d w / d x (n, nx) or None):
        J = sum_j w_j |u_j|^2."""

    @abstractmethod
    def set_grid(self, points: np.ndarray) -> None:
        """Enforce the path rows at these points (sorted, unique)."""

    @property
    @abstractmethod
    def dense_grid(self) -> np.ndarray: ...

    @abstractmethod
    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """The saved Bernstein coefficients (5, degree + 1) of the motion."""

    def motion(self, x: np.ndarray, points: np.ndarray) -> Samples:
        """The motion to report at ``points`` (no derivatives)."""
        return self.samples(x, points)

    def info(self, x: np.ndarray) -> dict:
        """What a Solution records of the formulation (basis, phase, quadrature)."""
        return {}

    def warm_start(self, solution) -> np.ndarray:
        """x of a neighbouring problem's :class:`~rabbit_pin.Solution` (same formulation and
        degree): its Bernstein coefficients through :meth:`decision`.

        Raises
        ------
        InvalidArgumentError
            If the solution's coefficients do not fit this formulation."""
        from ..errors import InvalidArgumentError

        c = np.asarray(solution.coefficients, dtype=float)
        want = (5, self.problem.degree + 1)
        if c.shape != want or solution.basis != self.basis_description:
            raise InvalidArgumentError(
                f"initial: a solution with coefficients {c.shape} in the basis "
                f"{solution.basis!r}; expected {want} in {self.basis_description!r} (the same "
                f"formulation and degree as the problem: zero_dynamics="
                f"{self.problem.zero_dynamics!r}, degree={self.problem.degree})"
            )
        return np.asarray(self.decision(c), dtype=float)

    def solved_problem(self, x: np.ndarray) -> ClimbProblem:
        """The problem as solved at x: with free ends, their values at x filled in."""
        return self.problem

    def extra_metrics(self, x: np.ndarray) -> dict:
        """Metrics of this formulation's own equalities (e.g. the duration error)."""
        return {}

    # ---------------------------------------------------------------- step rows (default none)
    def linear_equalities(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(A, b) with A x = b, or None."""
        return None

    def linear_inequalities(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(G, h) with G x <= h (normalized), or None."""
        return None

    def has_equalities(self) -> bool:
        """Whether :meth:`equalities` has rows (known without evaluating them)."""
        return False

    def has_inequalities(self) -> bool:
        """Whether :meth:`inequalities` has rows."""
        return False

    def equalities(self, x: np.ndarray, jac: bool = True) -> tuple | None:
        """Nonlinear equalities c(x) = 0 as (values, Jacobian or None), or None."""
        return None

    def inequalities(self, x: np.ndarray, jac: bool = True) -> tuple | None:
        """Nonlinear step inequalities c(x) <= 0 as (values, Jacobian or None), or None."""
        return None

    # ---------------------------------------------------------------- shared: cost
    def cost(self, x: np.ndarray, gradient: bool = False):
        """J = int sum u^2 dt [N^2 m^2 s], and dJ/dx if ``gradient``; or the problem's energy
        cost (:mod:`.energy_cost`)."""
        if self.energy is not None:
            return self.energy.cost(x, gradient)
        hit = self._cost_cache
        if gradient or (hit is not None and np.array_equal(hit[0], x)):
            u, du, w, dw = self._cost_terms(x)
        else:
            if self._value_cache is not None and np.array_equal(self._value_cache[0], x):
                return self._value_cache[1]  # the optimizer's callback asks again
            s, w, _ = self.quadrature(x)
            u = self.robot.inverse_dynamics(s.q, s.dq, s.ddq, self.problem.stance).u
        J = float(np.einsum("j,ji->", w, u**2))
        if not gradient:
            self._value_cache = (np.array(x, dtype=float, copy=True), J)
            return J
        g = 2.0 * np.einsum("j,ji,jiz->z", w, u, du)
        if dw is not None:
            g = g + np.sum(u**2, axis=1) @ dw
        return J, g

    def cost_gauss_newton(self, x: np.ndarray) -> np.ndarray:
        """Gauss-Newton Hessian of the cost, 2 sum_j w_j (du_j/dx)^T (du_j/dx) (PSD); for an
        energy cost its approximation (:mod:`.energy_cost`)."""
        if self.energy is not None:
            return self.energy.gauss_newton(x)
        _, du, w, _ = self._cost_terms(x)
        return 2.0 * np.einsum("j,jiz,jiy->zy", w, du, du)

    def clear_cache(self) -> None:
        """Forget the cached cost derivatives (for timing the real work)."""
        self._cost_cache = None
        self._value_cache = None
        if self.energy is not None:
            self.energy.clear()

    def _cost_terms(self, x: np.ndarray):
        """u, du/dx, w, dw/dx at the cost nodes; the last x is cached (the optimizer asks for
        the gradient and the Gauss-Newton Hessian at the same point)."""
        hit = self._cost_cache
        if hit is not None and np.array_equal(hit[0], x):
            return hit[1:]
        s, w, dw = self.quadrature(x, jac=True)
        dyn = Dynamics.along(self.robot, self.problem.stance, s, True)
        du = dyn.dtau_dx[:, 1:]
        self._cost_cache = (np.array(x, dtype=float, copy=True), dyn.idd.u, du, w, dw)
        return self._cost_cache[1:]

    # ---------------------------------------------------------------- shared: path rows
    def dynamics(self, x: np.ndarray, points: np.ndarray | None = None, jac: bool = True):
        """(Samples, Dynamics) at ``points`` (default :attr:`grid`)."""
        s = self.samples(x, points, jac=jac)
        return s, Dynamics.along(self.robot, self.problem.stance, s, jac)

    def path_rows(self, x: np.ndarray, points: np.ndarray | None = None, jac: bool = True) -> Rows:
        """Every nonlinear path row at ``points`` (default: the optimizer's grid)."""
        s, dyn = self.dynamics(x, points, jac)
        rows = path_rows(self.robot, self.problem, s, dyn, self.path_kinds, jac)
        if self.affine_kinds:
            return rows
        extra = [self.local_affine_rows(x, s, jac), self.extra_path_rows(x, s, jac)]
        return Rows.concatenate([rows, *[e for e in extra if e is not None]])

    def extra_path_rows(self, x: np.ndarray, s: Samples, jac: bool) -> Rows | None:
        """Rows of a formulation's own at the grid points (e.g. the phase's momentum)."""
        return None

    def linear_path_rows(self, points: np.ndarray | None = None):
        """Speed and joint-range rows as  G x <= h  at ``points`` (affine formulations). At the
        grid (``points`` None) they are built once per grid: every solve and row exchange on
        it asks again; at other points (the dense grid of every check) once per points. Treat
        the arrays as read-only."""
        if not self.affine_kinds:
            return np.zeros((0, self.size)), np.zeros(0), empty_rows(0)
        cached = self._linear_rows
        if points is None and cached is not None and cached[0] is self.grid:
            return cached[1]
        other = getattr(self, "_linear_rows_at", None)
        if points is not None and other is not None and np.array_equal(other[0], points):
            return other[1]
        pts, q0, dq0, jq, jdq = self.affine_motion(points)
        rows = affine_rows(self.problem, self.ranges, pts, q0, dq0, jq, jdq)
        if points is None:
            self._linear_rows = (self.grid, rows)
        else:
            self._linear_rows_at = (np.array(points, dtype=float, copy=True), rows)
        return rows

    def linear_values(self, x: np.ndarray, points: np.ndarray | None = None) -> Rows:
        G, h, info = self.linear_path_rows(points)
        return Rows(G @ x - h, G, info.kind, info.point, info.scale, info.slot)

    def affine_motion(self, points: np.ndarray | None):
        """(points, q0, dq0, jq, jdq): q = q0 + jq x and dq = dq0 + jdq x (affine only)."""
        raise NotImplementedError(f"{type(self).__name__} is not affine in x")

    def local_affine_rows(self, x: np.ndarray, s: Samples, jac: bool) -> Rows:
        """The speed and joint-range rows of a motion that is not affine in x, from its local
        affine model at x (values exact, Jacobian the motion's)."""
        nx = self.size
        jq = s.jq if jac else np.zeros((*s.q.shape, nx))
        jdq = s.jdq if jac else np.zeros((*s.q.shape, nx))
        q0 = s.q - np.einsum("jkx,x->jk", jq, x)
        dq0 = s.dq - np.einsum("jkx,x->jk", jdq, x)
        G, h, info = affine_rows(self.problem, self.ranges, s.points, q0, dq0, jq, jdq)
        return Rows(
            G @ x - h, G if jac else None, info.kind, info.point, info.scale, info.slot + 10_000
        )

    def tau_v_jacobian(self, x: np.ndarray, points: np.ndarray | None = None):
        """tau_v at ``points`` and d tau_v / d x (the initial guess fits it)."""
        s, dyn = self.dynamics(x, points, True)
        return dyn.idd.tau_v, dyn.dtau_dx[:, 0]


class RowCache:
    """Evaluates a formulation's path rows (with Jacobian) once per x, for the optimizer's
    separate calls of the rows and of their Jacobian; ``mask`` keeps a subset."""

    def __init__(self, form: Formulation, mask: np.ndarray | None = None) -> None:
        self.form, self.mask = form, mask
        self.x: np.ndarray | None = None
        self.rows: Rows | None = None
        self.nfev = 0

    def get(self, x: np.ndarray) -> Rows:
        if self.x is None or not np.array_equal(x, self.x):
            rows = self.form.path_rows(x)
            self.rows = rows if self.mask is None else rows.select(self.mask)
            self.x = x.copy()
            self.nfev += 1
        return self.rows


__all__ = ["DYNAMIC_KINDS", "Formulation", "RowCache", "Samples", "chain"]
