"""The ``solution.json`` format, read back: every field of a parsed file checked before a
:class:`~rabbit_pin.Solution` is made of it (:func:`check_solution_dict`).

A hand-edited or damaged file is refused with the field, the value and what was expected
(``Solution.load`` adds the file's path), instead of being read into something else
(``"success": "false"`` is not a success; a ``t`` ending at 50 s is not a 0.5 s step).
"""

from __future__ import annotations

import json
import math
from dataclasses import fields as dataclass_fields
from pathlib import Path

import numpy as np

from .errors import RabbitPinError, SolutionFileError
from .problem import ClimbProblem, Limits
from .stairs import Stairs

#: The ``format`` marker of a ``solution.json``.
SOLUTION_FORMAT = "rabbit_pin.solution/1"


class FieldError(Exception):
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
        raise FieldError(f"field '{where}{key}' = {_show(v)}; expected {what}")
    return float(v)


def _integer(d: dict, key: str, where: str, low: int | None = None) -> int:
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or (low is not None and v < low):
        raise FieldError(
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
        raise FieldError(f"field '{name}' = {_show(value)}; expected {what}")


def _check_problem(p: object) -> ClimbProblem:
    """The problem of a solution file, each field's type checked against the dataclasses
    (``ClimbProblem.from_dict`` alone would take ``"periodic": "false"`` as true)."""
    if not isinstance(p, dict):
        raise FieldError(f"field 'problem' = {_show(p)}; expected an object")
    parts = {"problem": (ClimbProblem(), p)}
    for key, cls in (("stairs", Stairs), ("limits", Limits)):
        if not isinstance(p.get(key), dict):
            raise FieldError(f"field 'problem.{key}' = {_show(p.get(key))}; expected an object")
        parts[f"problem.{key}"] = (cls(), p[key])
    for where, (default, given) in parts.items():
        known = {f.name for f in dataclass_fields(default)}
        unknown = sorted(set(given) - known)
        if unknown:
            raise FieldError(f"'{where}' has unknown fields {unknown}; expected some of {known}")
        for f in dataclass_fields(default):
            if f.name in given and f.name not in ("stairs", "limits"):
                _typed_like(getattr(default, f.name), given[f.name], f"{where}.{f.name}")
    try:
        return ClimbProblem.from_dict(p)
    except (RabbitPinError, TypeError, ValueError, KeyError) as exc:
        raise FieldError(f"field 'problem': {exc}") from None


def _array(d: dict, key: str, shape: tuple, name: str | None = None) -> np.ndarray:
    name = name or key
    try:
        a = np.array(d[key], dtype=float)
    except KeyError:
        raise FieldError(f"no field '{name}'; expected an array of shape {shape}") from None
    except (TypeError, ValueError):
        raise FieldError(
            f"field '{name}' = {_show(d[key])}; expected an array of numbers, shape {shape}"
        ) from None
    if a.shape != shape:
        raise FieldError(f"field '{name}' has shape {a.shape}; expected {shape}")
    if not np.all(np.isfinite(a)):
        raise FieldError(f"field '{name}' holds NaN or infinite values; expected finite numbers")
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
    raise FieldError(f"field '{name}' = {_show(value)}; expected a number")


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
        raise FieldError(f"field 'metrics' = {_show(m)}; expected an object")
    required = dict(REQUIRED_METRICS)
    for first, rest in METRIC_GROUPS:
        if first in m:
            required.update({first: None, **rest})
    for key, kind in required.items():
        name = f"metrics.{key}"
        if key not in m:
            raise FieldError(f"no field '{name}'; expected it in every solution")
        v = m[key]
        if kind is None and not _is_number(v):
            raise FieldError(f"field '{name}' = {_show(v)}; expected a number")
        if isinstance(kind, int) and not (
            isinstance(v, list) and len(v) == kind and all(_is_number(x) for x in v)
        ):
            raise FieldError(f"field '{name}' = {_show(v)}; expected a list of {kind} numbers")
        if kind is dict and not isinstance(v, dict):
            raise FieldError(f"field '{name}' = {_show(v)}; expected an object of numbers")
        if kind is str and not isinstance(v, str):
            raise FieldError(f"field '{name}' = {_show(v)}; expected a segment's name")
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
            raise FieldError(
                f"field 'metrics.{key}' = {_show(m[key])} but the saved samples give "
                f"{_show(np.round(value, 12).tolist())}; expected the metrics of these samples"
            )
    return m


def _check_header(d: object) -> None:
    """The format marker and the scalar fields' types."""
    if not isinstance(d, dict):
        raise FieldError(
            f"holds a {type(d).__name__} {_show(d)}; not a rabbit_pin solution (expected an "
            f"object with format {SOLUTION_FORMAT!r})"
        )
    if d.get("format") != SOLUTION_FORMAT:
        raise FieldError(
            f"field 'format' = {_show(d.get('format'))}; expected {SOLUTION_FORMAT!r} (not a "
            "rabbit_pin solution)"
        )
    if not isinstance(d.get("success"), bool):
        raise FieldError(f"field 'success' = {_show(d.get('success'))}; expected true or false")
    for key in ("message", "robot"):
        if (key in d or key == "message") and not isinstance(d.get(key), str):
            raise FieldError(f"field '{key}' = {_show(d.get(key))}; expected a string")
    for key, kind in (("evaluations", dict), ("solver", dict), ("history", list)):
        if (key in d or key != "history") and not isinstance(d.get(key), kind):
            what = "an object" if kind is dict else "a list"
            raise FieldError(f"field '{key}' = {_show(d.get(key))}; expected {what}")
    for key, value in d["evaluations"].items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise FieldError(
                f"field 'evaluations.{key}' = {_show(value)}; expected an integer >= 0"
            )


def _check_arrays(d: dict, problem: ClimbProblem) -> dict:
    """The samples (shapes against each other) and the coefficients (against the degree)."""
    n_t = d.get("t")
    if not isinstance(n_t, list) or len(n_t) < 2:
        raise FieldError(f"field 't' = {_show(n_t)}; expected a list of at least 2 times [s]")
    n = len(n_t)
    coefficients = d.get("coefficients")
    if not isinstance(coefficients, dict) or "bernstein" not in coefficients:
        raise FieldError(
            f"field 'coefficients' = {_show(coefficients)}; expected an object with 'bernstein'"
        )
    shapes = {"t": (n,), "q": (n, 5), "dq": (n, 5), "ddq": (n, 5), "u": (n, 4), "tau_v": (n,)}
    arr = {k: _array(d, k, shape) for k, shape in {**shapes, "grf": (n, 2)}.items()}
    shape = (5, problem.degree + 1)
    arr["coefficients"] = _array(coefficients, "bernstein", shape, "coefficients")
    return arr


def _check_times(t: np.ndarray, duration: float, metrics: dict, ordered: bool) -> None:
    """t runs from 0 to the step's duration (plus a formulation's ``duration_error``), and
    with ``ordered`` in order (no time runs back; not asked of a failed solve in the phase,
    whose times integrate a zero dynamics that may run back)."""
    duration_error = metrics.get("duration_error", 0.0)
    if not _is_number(duration_error) or not math.isfinite(duration_error):
        raise FieldError(
            f"field 'metrics.duration_error' = {_show(duration_error)}; expected a number"
        )
    end, tol = duration + duration_error, 1e-6 * max(1.0, duration)
    back = ordered and bool(np.any(np.diff(t) < 0.0))
    if abs(t[0]) > tol or abs(t[-1] - end) > tol or back:
        raise FieldError(
            f"field 't' runs from {t[0]:.9g} to {t[-1]:.9g} s"
            + (" and decreases somewhere" if back else "")
            + f"; expected times in order from 0 to the step's duration {end:.9g} s"
        )


def _check_phase(solver: dict, basis: str) -> None:
    """A solution in the phase (not in time) has its phase variable."""
    ph = solver.get("phase")
    finite = lambda v: _is_number(v) and math.isfinite(v)  # noqa: E731
    if (
        not isinstance(ph, dict)
        or not (isinstance(ph.get("c"), list) and len(ph["c"]) == 5)
        or not all(finite(v) for v in ph["c"])
        or not all(finite(ph.get(k)) for k in ("theta_plus", "theta_minus"))
        or ph["theta_plus"] == ph["theta_minus"]
    ):
        raise FieldError(
            f"field 'solver.phase' = {_show(ph)}; expected c (5 numbers) and distinct finite "
            f"theta_plus, theta_minus for the basis {basis!r}"
        )


def _check_robot_model(d: dict) -> dict | None:
    robot_model = d.get("robot_model")
    if robot_model is None:
        return None
    from .model.identity import check_record

    try:
        robot_model = check_record(robot_model, "field 'robot_model'")
    except RabbitPinError as exc:
        raise FieldError(str(exc)) from None
    if "robot" in d and d["robot"] != robot_model["model_name"]:
        raise FieldError(
            f"field 'robot' = {d['robot']!r} but 'robot_model.model_name' = "
            f"{robot_model['model_name']!r}; expected the same robot"
        )
    return robot_model


def check_solution_dict(d: object, feasibility_tol: float, time_basis: str) -> dict:
    """The fields of :class:`~rabbit_pin.Solution` from a parsed ``solution.json``, every one
    checked: the format marker, the types (``"success": "false"`` is refused, not read as
    true), the problem's fields against the dataclasses, the array shapes against each other
    and the problem's degree, ``t`` in order from 0 to the step's duration, finite samples,
    numeric metrics equal to the samples' extremes, and ``success`` consistent with
    ``metrics.max_violation <= feasibility_tol``. ``time_basis``: the basis of a solution in
    time (any other needs ``solver.phase``).

    Raises
    ------
    FieldError
        Naming the field, the value and what was expected (``Solution.load`` adds the file).
    """
    _check_header(d)
    success = d["success"]
    problem = _check_problem(d.get("problem"))
    arr = _check_arrays(d, problem)
    metrics = _check_metrics(d.get("metrics"), arr)
    basis = d["coefficients"].get("basis", time_basis)
    if not isinstance(basis, str):
        raise FieldError(f"field 'coefficients.basis' = {_show(basis)}; expected a string")
    _check_times(arr["t"], problem.duration, metrics, success or basis == time_basis)
    if basis != time_basis:
        _check_phase(d["solver"], basis)
    cost = _number(d, "cost", "", finite=success)
    if success and not metrics["max_violation"] <= feasibility_tol:
        raise FieldError(
            f"field 'success' = true but 'metrics.max_violation' = {metrics['max_violation']:.3g}"
            f" > {feasibility_tol:g}; expected a success to meet every limit"
        )
    return {
        "success": success,
        "status": _integer(d, "status", ""),
        "message": d["message"],
        "iterations": _integer(d, "iterations", "", low=0),
        "evaluations": dict(d["evaluations"]),
        "wall_time": _number(d, "wall_time", "", low=0.0),
        "cost": cost,
        "metrics": metrics,
        "problem": problem,
        "solver": dict(d["solver"]),
        "robot": d.get("robot", "rabbit"),
        "history": list(d.get("history", [])),
        "basis": basis,
        "robot_model": _check_robot_model(d),
        **arr,
    }


def read_json_file(path, name: str, hint: str, readable: str, kind: str) -> tuple[Path, object]:
    """The JSON file ``name`` of a run folder ``path`` (or the file ``path`` itself): its path
    and its parsed contents, or one :class:`SolutionFileError` naming the file (no such file,
    ``hint`` added; a directory; not readable as ``readable``; nested too deeply for a
    ``kind``)."""
    path = Path(path)
    if path.is_dir():
        path = path / name
    if path.is_dir():
        raise SolutionFileError(f"{path}: is a directory; expected a {name} file")
    try:
        return path, json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SolutionFileError(f"{path}: no such file; expected a {name}{hint}") from None
    except RecursionError:
        raise SolutionFileError(f"{path}: nested too deeply; not a rabbit_pin {kind}") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise SolutionFileError(f"{path}: not a readable {readable} ({exc})") from None


def read_solution_file(path, feasibility_tol: float, time_basis: str) -> tuple[Path, dict]:
    """A ``solution.json`` (or the directory holding one): its path and its fields, checked
    (:func:`check_solution_dict`).

    Raises
    ------
    SolutionFileError
        Naming the file, the field, the value and what was expected.
    """
    path, d = read_json_file(path, "solution.json", "", "JSON solution", "solution")
    try:
        return path, check_solution_dict(d, feasibility_tol, time_basis)
    except FieldError as exc:
        raise SolutionFileError(f"{path}: {exc}") from None
