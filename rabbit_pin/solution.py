"""The result of a solve: the step, its metrics on the dense grid, and its verdict.

A :class:`Solution` judges itself: ``success`` is True only if the optimizer converged *and*
every limit is met on the dense grid (``metrics["max_violation"] <= FEASIBILITY_TOL``), and
``message`` says why not (:func:`verdict`). It saves and loads itself as ``solution.json``
(written atomically) and prints its metrics beside the limits (:meth:`Solution.table`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
from pathlib import Path

import numpy as np

from .body import body_scale, least_body_clearance
from .errors import RabbitPinError, RobotMismatchError, SolutionFileError
from .limits import joint_ranges, required_clearance
from .model import Biped
from .outputs import replace_with
from .problem import ClimbProblem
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
#: The ``format`` marker of a ``solution.json``.
SOLUTION_FORMAT = "rabbit_pin.solution/1"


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
    swing), the body's (:func:`_body_metrics`), ``joint_range_slack`` [rad], ``boundary_error``
    [rad], ``cost_trapezoid``, ``violations`` (per limit, physical units, 0 when met),
    ``normalized_violations`` (each divided by its limit's scale) and ``max_violation`` (the
    largest of these). ``extra`` (a formulation's own equality
    errors, e.g. ``duration_error`` [s]) is added to the metrics and its absolute value to the
    violations. ``idd``: the inverse dynamics at these samples, if the caller has it.
    """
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
    range_slack, range_violation = _joint_range_margins(robot, problem, q)
    violations = {
        "torque": max(0.0, float(np.abs(u).max() - lim.torque)),
        "speed": max(0.0, float(np.abs(dq).max() - lim.speed)),
        "friction": max(0.0, float(np.max(np.abs(fx) - lim.mu * fz))),
        "normal": max(0.0, float(lim.normal_force - fz.min())),
        "clearance": max(0.0, float(np.max((need - clear)[interior]))) if interior.any() else 0.0,
        "joint_range": max(0.0, range_violation),
        "body": max(0.0, -body["min_body_clearance"]),
    }
    if problem.zero_dynamics in ("bound", "exact"):
        bound = lim.tau_v if problem.zero_dynamics == "bound" else EXACT_TAU_V_TOL
        violations["tau_v"] = max(0.0, float(np.abs(tau_v).max() - bound))
    imp = impact_metrics(robot, problem, q, dq)
    if problem.periodic:
        F = imp["impact_impulse"]
        violations["periodicity"] = imp["periodicity_residual"]
        violations["impact"] = max(0.0, MIN_IMPULSE - F[1], abs(F[0]) - lim.mu * F[1])
        violations["liftoff"] = max(0.0, MIN_LIFTOFF_SPEED - imp["liftoff_speed"])
    for key, value in (extra or {}).items():
        violations[key] = abs(value)
    scales = violation_scales(robot, problem)
    normalized = {k: float(violations[k] / scales.get(k, 1.0)) for k in violations}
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
        "boundary_error": boundary,
        "cost_trapezoid": float(np.trapezoid(np.sum(u**2, axis=1), t)),
        **imp,
        **(extra or {}),
        "violations": violations,
        "normalized_violations": normalized,
        "max_violation": float(max(normalized.values())),
    }


def violation_scales(robot: Biped, problem: ClimbProblem) -> dict:
    """What each limit's violation is divided by in ``normalized_violations`` (the limit, or
    the robot's weight for forces; 1 for a limit not listed: tau_v, periodicity, lift-off
    and a formulation's own equality errors)."""
    lim = problem.limits
    return {
        "torque": lim.torque,
        "speed": lim.speed,
        "friction": robot.total_mass * 9.81,
        "normal": robot.total_mass * 9.81,
        "clearance": max(lim.clearance, 1e-3),
        "joint_range": 1.0,
        "body": body_scale(problem),
        "impact": robot.total_mass,
    }


def _joint_range_margins(robot: Biped, problem: ClimbProblem, q) -> tuple[float, float]:
    """The least slack [rad] of every joint range and the largest violation (0 when met)."""
    range_slack, range_violation = np.inf, 0.0
    for row, off, lo, hi, _ in joint_ranges(robot, problem):
        val = q @ row + off
        range_slack = min(range_slack, float(np.min(np.minimum(val - lo, hi - val))))
        range_violation = max(range_violation, float(np.max(np.maximum(lo - val, val - hi))))
    return range_slack, range_violation


def _body_metrics(least: dict) -> dict:
    """``min_body_clearance`` [m]: the least exact signed distance of the body segments to the
    whole flight of stairs (``least``, each segment's, from
    :func:`~rabbit_pin.body.least_body_clearance`; negative = a segment inside the stairs, 0
    when fine: the stance foot stands on its tread), the segment where it is least
    (``min_body_clearance_segment``) and each segment's least (``body_clearance``)."""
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
        coefficients = {"basis": self.basis, "bernstein": self.coefficients.tolist()}
        if self.basis == TIME_BASIS:
            coefficients["monomial"] = self.polynomial.monomial().tolist()
        return {
            "format": SOLUTION_FORMAT,
            "robot": self.robot,
            **({} if self.robot_model is None else {"robot_model": self.robot_model}),
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "wall_time": self.wall_time,
            "cost": self.cost,
            "metrics": self.metrics,
            "problem": self.problem.to_dict(),
            "solver": self.solver,
            "coefficients": coefficients,
            "t": self.t.tolist(),
            "q": self.q.tolist(),
            "dq": self.dq.tolist(),
            "ddq": self.ddq.tolist(),
            "u": self.u.tolist(),
            "tau_v": self.tau_v.tolist(),
            "grf": self.grf.tolist(),
            "history": self.history,
        }

    def for_robot(self, robot: Biped) -> Solution:
        """This solution with the record of the robot it was solved for (name, fingerprint,
        URDF and how it was built: :func:`~rabbit_pin.model.identity.robot_record`), which
        :meth:`save` writes and :meth:`check_robot` compares."""
        from dataclasses import replace

        from .model.identity import robot_record

        return replace(self, robot=robot.model.name, robot_model=robot_record(robot))

    def check_robot(self, robot: Biped, what: str = "this") -> str | None:
        """Refuse another robot than the one this solution was solved for.

        With a recorded fingerprint (:meth:`for_robot`, every ``solution.json`` the CLI and
        the sweeps write) it must equal ``robot.fingerprint``; without one (an older file, or
        a solution in memory not given its robot) only the names can be compared.

        Returns
        -------
        str or None
            A note when a solution read from a file could only be compared by name (the CLI
            prints it as a warning line); None otherwise.

        Raises
        ------
        RobotMismatchError
            Naming both robots.
        """
        from .model.identity import describe, describe_robot

        source = f"{self.source}: " if self.source else ""
        rec = self.robot_model
        if rec is not None:
            if rec["fingerprint"] == robot.fingerprint:
                return None
            raise RobotMismatchError(
                f"{source}{what} solution was solved for robot {describe(rec)}, not for robot "
                f"{describe_robot(robot)}: another robot's physics; expected the same robot"
            )
        if robot.model.name != self.robot:
            raise RobotMismatchError(
                f"{source}{what} solution was solved for robot {self.robot!r}, not for robot "
                f"{robot.model.name!r} ({robot.urdf_path}); expected the same robot"
            )
        if self.source is None:  # in memory, not yet given its robot: nothing more to check
            return None
        return (
            f"{source}{what} solution records no robot fingerprint (written by an older "
            f"rabbit_pin); robot {self.robot!r} ({robot.urdf_path}) is taken by its name, "
            "unverified"
        )

    def load_robot(self) -> tuple[Biped, str | None]:
        """The robot this solution was solved for, and :meth:`check_robot`'s note.

        A recorded robot is built again from its own URDF, legs, locks and spec defaults
        (:func:`~rabbit_pin.model.identity.load_recorded`) and must have the recorded
        fingerprint; if that URDF is gone or changed, the built-in robot of the same name is
        taken if it has the fingerprint (a solution moved to another machine). A solution
        without a record names a built-in robot (as before the fingerprint; the note says so).

        Raises
        ------
        RobotMismatchError
            The recorded URDF is gone or describes another robot now, and no built-in one
            matches.
        RobotSpecError
            A solution without a record names no built-in robot.
        """
        from .errors import RobotSpecError, URDFError
        from .model import load_biped
        from .model.identity import describe, describe_robot, load_recorded
        from .model.spec import BUILTIN_ROBOTS

        where = self.source or "the solution"
        rec = self.robot_model
        if rec is None:
            if self.robot not in BUILTIN_ROBOTS:
                raise RobotSpecError(
                    where,
                    f"the solution was solved for robot {self.robot!r}, not a built-in one "
                    f"{BUILTIN_ROBOTS}, and records no robot file; expected --robot URDF_OR_SPEC",
                )
            robot = load_biped(self.robot)
            return robot, self.check_robot(robot, "the")
        found = None
        try:
            found = load_recorded(rec)
        except URDFError as exc:
            problem = f"its URDF cannot be loaded now ({exc})"
        else:
            if found.fingerprint == rec["fingerprint"]:
                return found, None
            problem = f"that URDF now describes robot {describe_robot(found)}"
        if rec["name"] in BUILTIN_ROBOTS:
            try:
                builtin = load_biped(rec["name"])
            except RabbitPinError:
                builtin = None
            if builtin is not None and builtin.fingerprint == rec["fingerprint"]:
                return builtin, None
        raise RobotMismatchError(
            f"{where}: the solution was solved for robot {describe(rec)}, but {problem}; "
            "expected that robot (restore its URDF, or pass it: --robot URDF_OR_SPEC)"
        )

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
        (:func:`check_solution_dict`).

        Raises
        ------
        SolutionFileError
            Naming the file, the field, the value and what was expected.
        """
        path = Path(path)
        if path.is_dir():
            path = path / "solution.json"
        if path.is_dir():
            raise SolutionFileError(f"{path}: is a directory; expected a solution.json file")
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise SolutionFileError(f"{path}: no such file; expected a solution.json") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise SolutionFileError(f"{path}: not a readable JSON solution ({exc})") from None
        except RecursionError:
            raise SolutionFileError(
                f"{path}: nested too deeply; not a rabbit_pin solution"
            ) from None
        try:
            fields_ = check_solution_dict(d)
        except _FieldError as exc:
            raise SolutionFileError(f"{path}: {exc}") from None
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
        return [
            (
                "min body clearance [m] (segment)",
                f"{m['min_body_clearance']:.4f} ({m['min_body_clearance_segment']})",
                ">= 0 (no segment inside the stairs)",
            )
        ]

    def table_rows(self) -> list[tuple[str, str, str]]:
        """The rows of :meth:`table`: (metric, this solution's value, the limit), as text."""
        m, lim = self.metrics, self.problem.limits
        return [
            ("cost J [N^2 m^2 s]", f"{self.cost:.6g}", "-"),
            (
                "max |u| per joint [N m]",
                " ".join(f"{v:.1f}" for v in m["max_abs_u"]),
                f"<= {lim.torque:g}",
            ),
            ("max |dq| [rad/s]", f"{m['max_abs_dq']:.3f}", f"<= {lim.speed:g}"),
            ("max friction |Fx|/Fz", f"{m['max_friction']:.4f}", f"<= {lim.mu:g}"),
            ("min Fz [N]", f"{m['min_fz']:.2f}", f">= {lim.normal_force:g}"),
            ("max |tau_v| [N m]", f"{m['max_abs_tau_v']:.4g}", "~0"),
            ("min clearance [m]", f"{m['min_clearance']:.4f}", f">= {lim.clearance:g}"),
            *self._body_rows(),
            ("boundary error [rad]", f"{m['boundary_error']:.2e}", "0"),
            *self._impact_rows(),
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


class _FieldError(Exception):
    """A field of a solution file that is not what :func:`check_solution_dict` expects."""


def _show(value: object, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _number(d: dict, key: str, where: str, finite: bool = True, low: float | None = None):
    v = d.get(key)
    if not _is_number(v) or (finite and not math.isfinite(v)) or (low is not None and v < low):
        what = "a finite number" if finite else "a number"
        what += "" if low is None else f" >= {low:g}"
        raise _FieldError(f"field '{where}{key}' = {_show(v)}; expected {what}")
    return float(v)


def _integer(d: dict, key: str, where: str, low: int | None = None) -> int:
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or (low is not None and v < low):
        raise _FieldError(
            f"field '{where}{key}' = {_show(v)}; expected an integer"
            + ("" if low is None else f" >= {low}")
        )
    return v


def _typed_like(default: object, value: object, name: str) -> None:
    """``value`` (from JSON) has the type of a dataclass field whose default is ``default``."""
    if isinstance(default, bool):
        ok, what = isinstance(value, bool), "true or false"
    elif isinstance(default, int):
        ok, what = isinstance(value, int) and not isinstance(value, bool), "an integer"
    elif isinstance(default, float):
        ok, what = _is_number(value), "a number"
    elif isinstance(default, str):
        ok, what = isinstance(value, str), "a string"
    elif isinstance(default, tuple):
        ok = isinstance(value, list) and len(value) == len(default)
        ok = ok and all(_is_number(v) for v in value)
        what = f"a list of {len(default)} numbers"
    elif default is None:  # Limits.knee: None or (lower, upper)
        ok = value is None or (
            isinstance(value, list) and len(value) == 2 and all(_is_number(v) for v in value)
        )
        what = "null or [lower, upper]"
    else:  # pragma: no cover - every field's default is one of the above
        ok, what = True, ""
    if not ok:
        raise _FieldError(f"field '{name}' = {_show(value)}; expected {what}")


def _check_problem(p: object) -> ClimbProblem:
    """The problem of a solution file, each field's type checked against the dataclasses
    (``ClimbProblem.from_dict`` alone would take ``"periodic": "false"`` as true)."""
    from .stairs import Stairs

    if not isinstance(p, dict):
        raise _FieldError(f"field 'problem' = {_show(p)}; expected an object")
    parts = {"problem": (ClimbProblem(), p)}
    for key, cls in (("stairs", Stairs), ("limits", ClimbProblem().limits.__class__)):
        if not isinstance(p.get(key), dict):
            raise _FieldError(f"field 'problem.{key}' = {_show(p.get(key))}; expected an object")
        parts[f"problem.{key}"] = (cls(), p[key])
    for where, (default, given) in parts.items():
        known = {f.name for f in dataclass_fields(default)}
        unknown = sorted(set(given) - known)
        if unknown:
            raise _FieldError(f"'{where}' has unknown fields {unknown}; expected some of {known}")
        for f in dataclass_fields(default):
            if f.name in given and f.name not in ("stairs", "limits"):
                _typed_like(getattr(default, f.name), given[f.name], f"{where}.{f.name}")
    try:
        return ClimbProblem.from_dict(p)
    except (RabbitPinError, TypeError, ValueError, KeyError) as exc:
        raise _FieldError(f"field 'problem': {exc}") from None


def _array(d: dict, key: str, shape: tuple, name: str | None = None) -> np.ndarray:
    name = name or key
    try:
        a = np.array(d[key], dtype=float)
    except KeyError:
        raise _FieldError(f"no field '{name}'; expected an array of shape {shape}") from None
    except (TypeError, ValueError):
        raise _FieldError(
            f"field '{name}' = {_show(d[key])}; expected an array of numbers, shape {shape}"
        ) from None
    if a.shape != shape:
        raise _FieldError(f"field '{name}' has shape {a.shape}; expected {shape}")
    if not np.all(np.isfinite(a)):
        raise _FieldError(f"field '{name}' holds NaN or infinite values; expected finite numbers")
    return a


def _check_metric_value(value: object, name: str) -> None:
    """A metric: a number (NaN allowed), a list of numbers, or an object of those; text only
    for the names of segments."""
    if _is_number(value):
        return
    if isinstance(value, list) and all(_is_number(v) for v in value):
        return
    if isinstance(value, dict):
        for k, v in value.items():
            _check_metric_value(v, f"{name}.{k}")
        return
    if isinstance(value, str) and name.endswith("_segment"):
        return
    raise _FieldError(f"field '{name}' = {_show(value)}; expected a number")


#: Metrics every solution has (what ``Solution.table`` prints), with the length of a list.
REQUIRED_METRICS = {
    "max_abs_u": 4,
    "max_abs_dq": None,
    "max_friction": None,
    "min_fz": None,
    "max_abs_tau_v": None,
    "min_clearance": None,
    "boundary_error": None,
    "max_violation": None,
    "violations": dict,
    "normalized_violations": dict,
}
#: Metrics that come together: when the first is there, so are the others.
METRIC_GROUPS = (
    ("periodicity_residual", {"impact_impulse": 2, "impact_friction": None, "liftoff_speed": None}),
    ("min_body_clearance", {"min_body_clearance_segment": str}),
)


def _check_metrics(m: object, arr: dict) -> dict:
    if not isinstance(m, dict):
        raise _FieldError(f"field 'metrics' = {_show(m)}; expected an object")
    required = dict(REQUIRED_METRICS)
    for first, rest in METRIC_GROUPS:
        if first in m:
            required.update({first: None, **rest})
    for key, kind in required.items():
        name = f"metrics.{key}"
        if key not in m:
            raise _FieldError(f"no field '{name}'; expected it in every solution")
        v = m[key]
        if kind is None and not _is_number(v):
            raise _FieldError(f"field '{name}' = {_show(v)}; expected a number")
        if isinstance(kind, int) and not (
            isinstance(v, list) and len(v) == kind and all(_is_number(x) for x in v)
        ):
            raise _FieldError(f"field '{name}' = {_show(v)}; expected a list of {kind} numbers")
        if kind is dict and not isinstance(v, dict):
            raise _FieldError(f"field '{name}' = {_show(v)}; expected an object of numbers")
        if kind is str and not isinstance(v, str):
            raise _FieldError(f"field '{name}' = {_show(v)}; expected a segment's name")
    for key, value in m.items():
        _check_metric_value(value, f"metrics.{key}")
    # the extremes of the saved dense samples are the ones reported
    own = {
        "max_abs_u": np.abs(arr["u"]).max(axis=0),
        "max_abs_dq": np.abs(arr["dq"]).max(),
        "max_abs_tau_v": np.abs(arr["tau_v"]).max(),
        "min_fz": arr["grf"][:, 1].min(),
    }
    for key, value in own.items():
        if not np.allclose(m[key], value, rtol=1e-9, atol=1e-12):
            raise _FieldError(
                f"field 'metrics.{key}' = {_show(m[key])} but the saved samples give "
                f"{_show(np.round(value, 12).tolist())}; expected the metrics of these samples"
            )
    return m


def check_solution_dict(d: object) -> dict:
    """The fields of :class:`Solution` from a parsed ``solution.json``, every one checked: the
    format marker, the types (``"success": "false"`` is refused, not read as true), the array
    shapes against each other and the problem's degree, ``t`` strictly increasing from 0 to
    the step's duration, finite samples, numeric metrics equal to the samples' extremes, and
    ``success`` consistent with ``metrics.max_violation``.

    Raises
    ------
    _FieldError
        Naming the field, the value and what was expected (``Solution.load`` adds the file).
    """
    if not isinstance(d, dict):
        raise _FieldError(
            f"holds a {type(d).__name__} {_show(d)}; not a rabbit_pin solution (expected an "
            f"object with format {SOLUTION_FORMAT!r})"
        )
    if d.get("format") != SOLUTION_FORMAT:
        raise _FieldError(
            f"field 'format' = {_show(d.get('format'))}; expected {SOLUTION_FORMAT!r} (not a "
            "rabbit_pin solution)"
        )
    if not isinstance(d.get("success"), bool):
        raise _FieldError(f"field 'success' = {_show(d.get('success'))}; expected true or false")
    for key in ("message", "robot"):
        if key in d or key == "message":
            if not isinstance(d.get(key), str):
                raise _FieldError(f"field '{key}' = {_show(d.get(key))}; expected a string")
    for key, kind in (("evaluations", dict), ("solver", dict), ("history", list)):
        if key in d or key != "history":
            if not isinstance(d.get(key), kind):
                what = "an object" if kind is dict else "a list"
                raise _FieldError(f"field '{key}' = {_show(d.get(key))}; expected {what}")
    for key, value in d["evaluations"].items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise _FieldError(
                f"field 'evaluations.{key}' = {_show(value)}; expected an integer >= 0"
            )
    success = d["success"]
    problem = _check_problem(d.get("problem"))
    n_t = d.get("t")
    if not isinstance(n_t, list) or len(n_t) < 2:
        raise _FieldError(f"field 't' = {_show(n_t)}; expected a list of at least 2 times [s]")
    n = len(n_t)
    coefficients = d.get("coefficients")
    if not isinstance(coefficients, dict) or "bernstein" not in coefficients:
        raise _FieldError(
            f"field 'coefficients' = {_show(coefficients)}; expected an object with 'bernstein'"
        )
    basis = coefficients.get("basis", TIME_BASIS)
    if not isinstance(basis, str):
        raise _FieldError(f"field 'coefficients.basis' = {_show(basis)}; expected a string")
    shapes = {
        "t": (n,),
        "q": (n, 5),
        "dq": (n, 5),
        "ddq": (n, 5),
        "u": (n, 4),
        "tau_v": (n,),
        "grf": (n, 2),
    }
    arr = {k: _array(d, k, shape) for k, shape in shapes.items()}
    arr["coefficients"] = _array(coefficients, "bernstein", (5, problem.degree + 1), "coefficients")
    metrics_ = _check_metrics(d.get("metrics"), arr)
    t, T = arr["t"], problem.duration
    duration_error = metrics_.get("duration_error", 0.0)
    if not _is_number(duration_error) or not math.isfinite(duration_error):
        raise _FieldError(
            f"field 'metrics.duration_error' = {_show(duration_error)}; expected a number"
        )
    end, tol = T + duration_error, 1e-6 * max(1.0, T)
    if abs(t[0]) > tol or abs(t[-1] - end) > tol or np.any(np.diff(t) <= 0.0):
        raise _FieldError(
            f"field 't' runs from {t[0]:.9g} to {t[-1]:.9g} s"
            + (" and is not strictly increasing" if np.any(np.diff(t) <= 0.0) else "")
            + f"; expected strictly increasing times from 0 to the step's duration {end:.9g} s"
        )
    if basis != TIME_BASIS:
        ph = d["solver"].get("phase")
        if (
            not isinstance(ph, dict)
            or not (isinstance(ph.get("c"), list) and len(ph["c"]) == 5)
            or not all(_is_number(v) and math.isfinite(v) for v in ph["c"])
            or not all(
                _is_number(ph.get(k)) and math.isfinite(ph[k])
                for k in ("theta_plus", "theta_minus")
            )
            or ph["theta_plus"] == ph["theta_minus"]
        ):
            raise _FieldError(
                f"field 'solver.phase' = {_show(ph)}; expected c (5 numbers) and distinct finite "
                f"theta_plus, theta_minus for the basis {basis!r}"
            )
    cost = _number(d, "cost", "", finite=success)
    if success and not metrics_["max_violation"] <= FEASIBILITY_TOL:
        raise _FieldError(
            f"field 'success' = true but 'metrics.max_violation' = {metrics_['max_violation']:.3g}"
            f" > {FEASIBILITY_TOL:g}; expected a success to meet every limit"
        )
    robot_model = d.get("robot_model")
    if robot_model is not None:
        from .model.identity import check_record

        try:
            robot_model = check_record(robot_model, "field 'robot_model'")
        except RabbitPinError as exc:
            raise _FieldError(str(exc)) from None
        if "robot" in d and d["robot"] != robot_model["model_name"]:
            raise _FieldError(
                f"field 'robot' = {d['robot']!r} but 'robot_model.model_name' = "
                f"{robot_model['model_name']!r}; expected the same robot"
            )
    return {
        "success": success,
        "status": _integer(d, "status", ""),
        "message": d["message"],
        "iterations": _integer(d, "iterations", "", low=0),
        "evaluations": dict(d["evaluations"]),
        "wall_time": _number(d, "wall_time", "", low=0.0),
        "cost": cost,
        "metrics": metrics_,
        "problem": problem,
        "solver": dict(d["solver"]),
        "robot": d.get("robot", "rabbit"),
        "history": list(d.get("history", [])),
        "basis": basis,
        "robot_model": robot_model,
        **arr,
    }
