"""The result of a solve: the step, its metrics on the dense grid, and its verdict.

A :class:`Solution` judges itself: ``success`` is True only if the optimizer converged *and*
every limit is met on the dense grid (``metrics["max_violation"] <= FEASIBILITY_TOL``), and
``message`` says why not (:func:`verdict`). It saves and loads itself as ``solution.json``
(written atomically) and prints its metrics beside the limits (:meth:`Solution.table`).
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .body import body_scale, least_body_clearance
from .energy import cost_row, energy_metrics, energy_rows
from .errors import RabbitPinError
from .limits import TORSO_ROW, joint_ranges, required_clearance
from .model import Biped
from .outputs import replace_with
from .problem import ClimbProblem
from .solution_file import SOLUTION_FORMAT, read_solution_file
from .trajectory import Polynomial
from .transition import MIN_IMPULSE, MIN_LIFTOFF_SPEED, impact_metrics

#: |tau_v| allowed on the dense grid in zero-dynamics mode "exact" (rounding error) [N m].
EXACT_TAU_V_TOL = 1e-6
#: A solution is feasible when no limit is violated by more than this (normalized).
FEASIBILITY_TOL = 1e-6
#: ``Solution.status`` of a solve whose optimizer never ran (e.g. its seed failed).
NOT_STARTED = -1
#: How ``Solution.coefficients`` parametrize q: Bernstein polynomials in normalized time.
TIME_BASIS = "bernstein in s = t/T, shape (5, degree+1)"


@dataclass(frozen=True)
class Phase:
    """The phase variable of a virtual-constraint solution: theta = c.q runs from
    ``theta_plus`` (lift-off) to ``theta_minus`` (touch-down) [rad]."""

    c: np.ndarray
    theta_plus: float
    theta_minus: float


def metrics(
    robot: Biped, problem: ClimbProblem, t, q, dq, ddq, extra: dict | None = None, idd=None
) -> dict:
    """Every reported metric, from a trajectory sampled on a grid.

    Returns a dict of plain floats/lists: ``max_abs_u`` (per joint, [N m]), ``max_abs_u_all``,
    ``max_abs_dq`` [rad/s], ``max_friction`` (max |F_x|/F_z), ``min_fz`` [N], ``max_abs_tau_v``
    [N m], ``min_clearance`` [m] (exact swing-tibia distance to the stairs where the full margin
    applies), ``min_clearance_slack`` [m] (clearance minus the ramped requirement, over the whole
    swing), the body's (:func:`_body_metrics`), ``joint_range_slack`` [rad],
    ``torso_lean_range`` (the least and the largest phi3 = q1 - q2 - q3 [rad]), ``boundary_error``
    [rad], ``cost_trapezoid``, the energy metrics (:func:`~rabbit_pin.energy.energy_metrics`),
    ``violations`` (per limit, physical units, 0 when met), ``normalized_violations`` (each
    over its limit's scale, as the optimizer's rows are) and ``max_violation`` (the largest).
    ``extra`` (a formulation's equality errors, e.g. ``duration_error`` [s]) joins the metrics
    and its absolute value the violations. ``idd``: the inverse dynamics here, if known."""
    lim, T = problem.limits, problem.duration
    idd = robot.inverse_dynamics(q, dq, ddq, problem.stance) if idd is None else idd
    u, tau_v, fx, fz = idd.u, idd.tau_v, idd.grf[:, 0], idd.grf[:, 1]
    friction = np.abs(fx) / np.where(fz > 0.0, fz, np.nan)
    least, clear = least_body_clearance(robot, problem, q, t)  # clear: NaN at t = 0 and T
    ramp = lim.clearance_ramp * T
    need = required_clearance(problem, t, T)
    interior = (t > 0.0) & (t < T)
    full = (t >= ramp) & (t <= T - ramp)
    body = _body_metrics(least)
    range_slack, range_violation, range_normalized = _joint_range_margins(robot, problem, q)
    lean = q @ TORSO_ROW
    violations = {
        "torque": max(0.0, float(np.abs(u).max() - lim.torque)),
        "speed": max(0.0, float(np.abs(dq).max() - lim.speed)),
        "friction": max(0.0, float(np.max(np.abs(fx) - lim.mu * fz))),
        "normal": max(0.0, float(lim.normal_force - fz.min())),
        "clearance": max(0.0, float(np.max((need - clear)[interior]))) if interior.any() else 0.0,
        "joint_range": max(0.0, range_violation),
        "body": max(0.0, -body["min_body_clearance"]),
    }
    if lim.torso is not None:
        violations["torso"] = float(max(0.0, lim.torso[0] - lean.min(), lean.max() - lim.torso[1]))
    if problem.zero_dynamics in ("bound", "exact"):
        bound = lim.tau_v if problem.zero_dynamics == "bound" else EXACT_TAU_V_TOL
        violations["tau_v"] = max(0.0, float(np.abs(tau_v).max() - bound))
    imp = impact_metrics(robot, problem, q, dq)
    if problem.periodic:
        F = imp["impact_impulse"]
        violations["periodicity"] = imp["periodicity_residual"]
        violations["impact"] = max(0.0, MIN_IMPULSE - F[1], abs(F[0]) - lim.mu * F[1])
        violations["liftoff"] = max(0.0, MIN_LIFTOFF_SPEED - imp["liftoff_speed"])
    violations.update(problem.end_violations())
    for key, value in (extra or {}).items():
        violations[key] = abs(value)
    scales = violation_scales(robot, problem)
    normalized = {k: float(violations[k] / scales.get(k, 1.0)) for k in violations}
    normalized["joint_range"] = max(0.0, range_normalized)  # each range over its width
    boundary = max(
        float(np.abs(q[0] - np.array(problem.q_start)).max()),
        float(np.abs(q[-1] - np.array(problem.q_end)).max()),
    )
    return {
        "max_abs_u": np.abs(u).max(axis=0).tolist(),
        "max_abs_u_all": float(np.abs(u).max()),
        "max_abs_dq": float(np.abs(dq).max()),
        "max_friction": float(np.nanmax(friction)),
        "min_fz": float(fz.min()),
        "max_abs_tau_v": float(np.abs(tau_v).max()),
        "min_clearance": float(clear[full].min()) if full.any() else float("nan"),
        "min_clearance_slack": float((clear - need)[interior].min()) if interior.any() else 0.0,
        **body,
        "joint_range_slack": float(range_slack),
        "torso_lean_range": [float(lean.min()), float(lean.max())],
        "boundary_error": boundary,
        "cost_trapezoid": float(np.trapezoid(np.sum(u**2, axis=1), t)),
        **energy_metrics(robot, problem.stance, t, q, dq, idd.tau),
        **imp,
        **(extra or {}),
        "violations": violations,
        "normalized_violations": normalized,
        "max_violation": float(max(normalized.values())),
    }


def violation_scales(robot: Biped, problem: ClimbProblem) -> dict:
    """What each limit's violation is divided by in ``normalized_violations``: the limit, the
    robot's weight for forces, 1 for the others (tau_v, periodicity, lift-off, equalities)."""
    lim = problem.limits
    return {
        "torque": lim.torque,
        "speed": lim.speed,
        "friction": robot.total_mass * 9.81,
        "normal": robot.total_mass * 9.81,
        "clearance": max(lim.clearance, 1e-3),
        "joint_range": 1.0,  # normalized range by range, over each one's width
        "torso": 1.0 if lim.torso is None else lim.torso[1] - lim.torso[0],
        "body": body_scale(problem),
        "impact": robot.total_mass,
    }


def _joint_range_margins(robot: Biped, problem: ClimbProblem, q) -> tuple[float, float, float]:
    """The least slack [rad] of every joint range, the largest violation (0 when met) and the
    largest violation over its range's width (as the optimizer's rows are normalized)."""
    range_slack, range_violation, normalized = np.inf, 0.0, 0.0
    for row, off, lo, hi, name in joint_ranges(robot, problem):
        if name == "torso":  # its own metric
            continue
        val = q @ row + off
        range_slack = min(range_slack, float(np.min(np.minimum(val - lo, hi - val))))
        excess = float(np.max(np.maximum(lo - val, val - hi)))
        range_violation = max(range_violation, excess)
        normalized = max(normalized, excess / (hi - lo))
    return range_slack, range_violation, normalized


def _body_metrics(least: dict) -> dict:
    """``min_body_clearance`` [m], the least signed distance of the body segments to the stairs
    (``least``: each segment's, :func:`~rabbit_pin.body.least_body_clearance`; < 0 inside, 0
    at the stance foot), its segment (``min_body_clearance_segment``), ``body_clearance``."""
    worst = min(least, key=least.get)
    return {
        "min_body_clearance": least[worst],
        "min_body_clearance_segment": worst,
        "body_clearance": least,
    }


@dataclass(frozen=True)
class Solution:
    """The result of :func:`solve`: status, timings, cost, metrics and the dense trajectory.

    ``success`` is True only if the optimizer reported convergence and no limit is violated on
    the dense grid (``metrics["max_violation"] <= 1e-6``); ``message`` says why not.
    ``robot`` is the robot's model name; ``robot_model`` the record of the robot itself
    (:meth:`for_robot`: name, fingerprint, URDF; None when not given, or in a file older than
    the fingerprint), which :meth:`check_robot` and :meth:`load_robot` use. ``source`` is the
    file the solution was loaded from (not saved).
    """

    success: bool
    status: int
    message: str
    iterations: int
    evaluations: dict
    wall_time: float
    cost: float
    metrics: dict
    problem: ClimbProblem
    solver: dict
    coefficients: np.ndarray
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    u: np.ndarray
    tau_v: np.ndarray
    grf: np.ndarray
    robot: str = "rabbit"
    history: list = field(default_factory=list)
    basis: str = TIME_BASIS
    robot_model: dict | None = None
    source: str | None = field(default=None, compare=False, repr=False)

    @property
    def polynomial(self) -> Polynomial:
        """q(t) of a time-polynomial solution."""
        if self.basis != TIME_BASIS:
            raise RabbitPinError(f"this solution's q is not a polynomial in time ({self.basis})")
        return Polynomial(self.coefficients, self.problem.duration)

    @property
    def phase(self) -> Phase | None:
        """The phase variable of a virtual-constraint solution (None: polynomials in time)."""
        ph = self.solver.get("phase")
        if ph is None:
            return None
        return Phase(np.asarray(ph["c"], float), float(ph["theta_plus"]), float(ph["theta_minus"]))

    def to_dict(self) -> dict:
        """The ``solution.json`` content as plain JSON values (copies, not this solution's)."""
        coefficients = {"basis": self.basis, "bernstein": self.coefficients.tolist()}
        if self.basis == TIME_BASIS:
            coefficients["monomial"] = self.polynomial.monomial().tolist()
        own = dict(
            zip(
                ("evaluations", "metrics", "solver", "history", "robot_model"),
                copy.deepcopy(
                    [self.evaluations, self.metrics, self.solver, self.history, self.robot_model]
                ),
                strict=True,
            )
        )
        return {
            "format": SOLUTION_FORMAT,
            "robot": self.robot,
            **({} if self.robot_model is None else {"robot_model": own["robot_model"]}),
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "iterations": self.iterations,
            "evaluations": own["evaluations"],
            "wall_time": self.wall_time,
            "cost": self.cost,
            "metrics": own["metrics"],
            "problem": self.problem.to_dict(),
            "solver": own["solver"],
            "coefficients": coefficients,
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "dq": self.dq.tolist(),
            "ddq": self.ddq.tolist(),
            "u": self.u.tolist(),
            "tau_v": self.tau_v.tolist(),
            "grf": self.grf.tolist(),
            "history": own["history"],
        }

    def for_robot(self, robot: Biped) -> Solution:
        """This solution with the record of the robot it was solved for (name, fingerprint,
        URDF and how it was built: :func:`~rabbit_pin.model.identity.robot_record`), which
        :meth:`save` writes and :meth:`check_robot` compares."""
        from .model.identity import robot_record

        return replace(self, robot=robot.model.name, robot_model=robot_record(robot))

    def check_robot(self, robot: Biped, what: str = "this") -> str | None:
        """Refuse (RobotMismatchError, naming both) another robot than the one this solution
        was solved for: its recorded fingerprint (:meth:`for_robot`), or without one the
        names (:func:`~rabbit_pin.model.identity.compare_robot`). Returns a note when a
        solution read from a file could only be compared by name (the CLI's warning line)."""
        from .model.identity import compare_robot

        return compare_robot(self.robot_model, self.robot, robot, self.source, what)

    def load_robot(self) -> tuple[Biped, str | None]:
        """The robot this solution was solved for and :meth:`check_robot`'s note: the
        recorded one (:func:`~rabbit_pin.model.load.load_recorded`: its own URDF, fingerprint
        checked; RobotMismatchError if gone or changed), or without a record the built-in
        robot it names (RobotSpecError if none)."""
        from .errors import RobotSpecError
        from .model import load_biped
        from .model.load import load_recorded
        from .model.spec import BUILTIN_ROBOTS

        where = self.source or "the solution"
        if self.robot_model is not None:
            return load_recorded(self.robot_model, where), None
        if self.robot not in BUILTIN_ROBOTS:
            raise RobotSpecError(
                where,
                f"the solution was solved for robot {self.robot!r}, not a built-in one "
                f"{BUILTIN_ROBOTS}, and records no robot file; expected --robot URDF_OR_SPEC",
            )
        robot = load_biped(self.robot)
        return robot, self.check_robot(robot, "the")

    def save(self, path: str | Path) -> Path:
        """Write ``solution.json`` atomically (``path`` may be a directory); an unusable path
        raises :class:`~rabbit_pin.errors.OutputError`, and so does a file there that
        rabbit_pin did not write (:func:`~rabbit_pin.outputs.replace_owned`)."""
        from .outputs import check_output_dir, check_output_file, replace_owned

        path = Path(path)
        if path.suffix == ".json" and not path.is_dir():
            check_output_file(path, "the solution", (".json",))
        else:
            path = check_output_dir(path, "the solution") / "solution.json"
        text = json.dumps(self.to_dict(), indent=1)
        return replace_owned(path, lambda tmp: tmp.write_text(text, encoding="utf-8"), "save")

    @classmethod
    def load(cls, path: str | Path) -> Solution:
        """Read a ``solution.json`` (or the directory holding one), every field checked
        (:func:`~rabbit_pin.solution_file.read_solution_file`).

        Raises
        ------
        SolutionFileError
            Naming the file, the field, the value and what was expected.
        """
        path, fields_ = read_solution_file(path, FEASIBILITY_TOL, TIME_BASIS)
        return cls(**fields_, source=str(path))

    def _impact_rows(self) -> list[tuple[str, str, str]]:
        m, per = self.metrics, self.problem.periodic
        if "periodicity_residual" not in m:  # a solution.json from before the impact metrics
            return []
        F = m["impact_impulse"]
        return [
            (
                "periodicity |dq(0) - dq+| [rad/s]",
                f"{m['periodicity_residual']:.2e}",
                "0 (periodic)" if per else "not required",
            ),
            (
                "impact impulse Fx, Fz [N s]; |Fx|/Fz",
                f"{F[0]:.2f}, {F[1]:.2f}; {m['impact_friction']:.3f}",
                f"Fz > 0, <= {self.problem.limits.mu:g}" if per else "not required",
            ),
            (
                "old stance foot lift-off speed [m/s]",
                f"{m['liftoff_speed']:.3f}",
                "> 0" if per else "not required",
            ),
        ]

    def _body_rows(self) -> list[tuple[str, str, str]]:
        m = self.metrics
        if "min_body_clearance" not in m:  # a solution.json from before the body metric
            return []
        return [("min body clearance [m] (segment)",
                 f"{m['min_body_clearance']:.4f} ({m['min_body_clearance_segment']})",
                 ">= 0 (no segment inside the stairs)")]  # fmt: skip

    def _free_rows(self) -> list[tuple[str, str, str]]:
        """The free ends' values (a free posture or duration), and the torso's lean when it is
        free to move or limited."""
        p, out = self.problem, []
        if p.free_posture:
            out.append(("lift-off posture q(0) [rad]", " ".join(f"{v:.4f}" for v in p.q_start),
                        "free (optimized)"))  # fmt: skip
            half = 0.5 * p.stairs.tread - p.foot_margin
            out.append(("foot offset on its tread [m]", f"{p.stairs.foot_offset:+.4f}",
                        f"within +-{half:g} (free)"))  # fmt: skip
        if p.free_duration is not None:
            lo, hi = p.free_duration
            bound = self.solver.get("free", {}).get("duration_on_bound")
            where = f" (on its {bound} bound)" if bound else ""
            out.append(("duration T [s]", f"{p.duration:.4f}{where}", f"free in [{lo:g}, {hi:g}]"))
        lean = self.metrics.get("torso_lean_range")
        if lean is not None and (p.free_posture or p.limits.torso is not None):
            limit = (
                "no limit" if p.limits.torso is None else "in [{:g}, {:g}]".format(*p.limits.torso)
            )
            out.append(("torso lean phi3 [rad] (min, max)", f"{lean[0]:.3f}, {lean[1]:.3f}",
                        limit))  # fmt: skip
        return out

    def table_rows(self) -> list[tuple[str, str, str]]:
        """The rows of :meth:`table`: (metric, this solution's value, the limit), as text."""
        m, lim = self.metrics, self.problem.limits
        return [
            cost_row(self.problem.cost, self.cost),
            (
                "max |u| per joint [N m]",
                " ".join(f"{v:.1f}" for v in m["max_abs_u"]),
                f"<= {lim.torque:g}",
            ),
            ("max |dq| [rad/s]", f"{m['max_abs_dq']:.3f}", f"<= {lim.speed:g}"),
            ("max friction |Fx|/Fz", f"{m['max_friction']:.4f}", f"<= {lim.mu:g}"),
            ("min Fz [N]", f"{m['min_fz']:.2f}", f">= {lim.normal_force:g}"),
            (
                "max |tau_v| [N m]",
                f"{m['max_abs_tau_v']:.4g}",
                {"bound": f"<= {lim.tau_v:g}", "exact": f"<= {EXACT_TAU_V_TOL:g}"}.get(
                    self.problem.zero_dynamics, "0 at the collocation points"
                ),
            ),
            ("min clearance [m]", f"{m['min_clearance']:.4f}", f">= {lim.clearance:g}"),
            *self._body_rows(),
            ("boundary error [rad]", f"{m['boundary_error']:.2e}", "0"),
            *self._free_rows(),
            *self._impact_rows(),
            *energy_rows(m),
            ("max violation (normalized)", f"{m['max_violation']:.2e}", "0"),
            ("iterations / wall time", f"{self.iterations} / {self.wall_time:.2f} s", "-"),
        ]

    def table(self) -> str:
        """Metrics beside the paper's figures, as aligned text."""
        rows = self.table_rows()
        w0 = max(len(r[0]) for r in rows)
        w1 = max(len(r[1]) for r in rows)
        head = f"{'metric':<{w0}}  {'this solution':<{w1}}  paper / limit"
        lines = [head, "-" * len(head)]
        lines += [f"{a:<{w0}}  {b:<{w1}}  {c}" for a, b, c in rows]
        return "\n".join(lines)


def verdict(converged: bool, feasible: bool, status: int, message: str, met: dict, where=""):
    """A solution's message: converged and feasible, not converged (why), or converged but
    violating a limit on the dense grid (which, by how much in its own units). The limit named
    is the one with the largest normalized violation (``met["normalized_violations"]``, the
    one ``max_violation`` is), not the largest number in physical units."""
    if converged and feasible:
        return f"converged: {message}"
    if status == NOT_STARTED:
        return f"not solved: {message}"
    normalized = met["normalized_violations"]
    worst = max(normalized, key=normalized.get)
    if not converged:
        last = "" if feasible else f"; at its last point {worst} is violated by "
        last += "" if feasible else f"{met['violations'][worst]:.3g}"
        return f"optimizer did not converge (status {status}): {message}{last}"
    return (
        f"converged at the samples but a limit is violated on the dense grid{where}: {worst} by "
        f"{met['violations'][worst]:.3g}"
    )


def write_atomically(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder and a rename, so
    that a reader (or a crash) never sees a half-written file."""
    return replace_with(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
