"""``simulation.json``: a simulated climb saved for the viewer, and read back (every field
checked), with the robot it was simulated with and the solution file it tracked."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from ..errors import RabbitPinError, SolutionFileError
from ..solution_file import read_json_file

SIMULATION_FORMAT = "rabbit_pin.simulation/1"


def _solution_file(where: Path) -> Path:
    return where / "solution.json" if where.is_dir() else where


def write_simulation(path: str | Path, robot, reports, samples, extra: dict) -> Path:
    """Write ``simulation.json`` (``path`` may be a directory).

    Parameters
    ----------
    robot : Biped or str
        The robot simulated: its record (name, fingerprint, URDF:
        :func:`~rabbit_pin.model.identity.robot_record`) is stored under ``"robot_model"``
        and its model name under ``"robot"`` (a str: the name only, nothing to check later).
    extra : dict
        More fields; ``extra["solution"]``, the solution file (or its folder) simulated, is
        stored relative to the simulation file's folder, with that file's SHA-256
        (``"solution_sha256"``), so that a reader sees when the solution has changed since.

    Raises
    ------
    OutputError
        An unusable path, or a file there that rabbit_pin did not write
        (:func:`~rabbit_pin.outputs.replace_owned`).
    """
    from ..outputs import check_output_dir, check_output_file, file_digest, replace_owned

    path = Path(path)
    if path.suffix == ".json" and not path.is_dir():
        check_output_file(path, "simulation.json", (".json",))
    else:
        path = check_output_dir(path, "simulation.json") / "simulation.json"
    extra = dict(extra)
    if "solution" in extra:
        where = Path(extra["solution"]).resolve()
        extra["solution"] = os.path.relpath(where, path.parent.resolve())
        with_file = _solution_file(where)
        if with_file.is_file():
            extra["solution_sha256"] = file_digest(with_file)["sha256"]
    if isinstance(robot, str):
        who = {"robot": robot}
    else:
        from ..model.identity import robot_record

        who = {"robot": robot.model.name, "robot_model": robot_record(robot)}
    data = {
        "format": SIMULATION_FORMAT,
        **who,
        "steps": [r.__dict__ | {"ok": r.ok} for r in reports],
        "samples": samples,
        **extra,
    }
    text = json.dumps(data, indent=1, default=float)
    return replace_owned(path, lambda tmp: tmp.write_text(text, encoding="utf-8"), "simulate")


def _check_sample(s: object, i: int) -> None:
    """One step of ``samples``: t (N,) non-decreasing, q (N, 5), stance, foot (2,), finite."""
    from ..model import STANCES

    where = f"samples[{i}]"
    if not isinstance(s, dict):
        raise ValueError(f"'{where}' = {type(s).__name__}; expected an object")
    for key in ("t", "q", "stance", "foot"):
        if key not in s:
            raise ValueError(f"'{where}' has no '{key}'; expected t, q, stance and foot")
    arrays = {}
    for key in ("t", "q", "foot"):
        try:
            arrays[key] = np.array(s[key], dtype=float)
        except (TypeError, ValueError):
            raise ValueError(
                f"'{where}.{key}' = {str(s[key])[:40]!r}; expected numbers"
                + (" [s]" if key == "t" else "")
            ) from None
    t, q, foot = arrays["t"], arrays["q"], arrays["foot"]
    if t.ndim != 1 or t.shape[0] < 1:
        raise ValueError(f"'{where}.t' has shape {t.shape}; expected (N,) times [s]")
    if q.shape != (t.shape[0], 5):
        raise ValueError(f"'{where}.q' has shape {q.shape}; expected ({t.shape[0]}, 5)")
    if foot.shape != (2,):
        raise ValueError(f"'{where}.foot' has shape {foot.shape}; expected (2,), x and z [m]")
    for name, a in (("t", t), ("q", q), ("foot", foot)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"'{where}.{name}' holds NaN or infinite values")
    if np.any(np.diff(t) < 0.0):
        raise ValueError(f"'{where}.t' decreases somewhere; expected non-decreasing times")
    if s["stance"] not in STANCES:
        raise ValueError(f"'{where}.stance' = {s['stance']!r}; expected one of {STANCES}")


def read_simulation(path: str | Path) -> tuple[dict, Path]:
    """A ``simulation.json`` (or the directory holding one) and the solution file it simulated.

    Every field the viewer uses is checked: the format, ``samples`` (per step ``t`` in order,
    ``q`` of shape (N, 5), ``stance``, ``foot``, all finite, times going on from step to
    step), ``solution`` (a path), and ``robot_model`` when there is one.

    Raises
    ------
    SolutionFileError
        If it is missing, not JSON, or a field is not what is expected (naming it).
    """
    path, data = read_json_file(
        path, "simulation.json", " (rabbit-pin simulate DIR)", "simulation", "simulation"
    )
    if not isinstance(data, dict) or data.get("format") != SIMULATION_FORMAT:
        raise SolutionFileError(f"{path}: not a rabbit_pin simulation (format {SIMULATION_FORMAT})")
    samples = data.get("samples")
    if not isinstance(samples, list) or not samples:
        raise SolutionFileError(
            f"{path}: 'samples' = {str(samples)[:40]!r}; expected a list of steps with t, q, "
            "stance and foot"
        )
    try:
        for i, s in enumerate(samples):
            _check_sample(s, i)
        for i in range(1, len(samples)):
            if samples[i]["t"][0] < samples[i - 1]["t"][-1]:
                raise ValueError(
                    f"'samples[{i}].t' starts at {samples[i]['t'][0]} s, before step {i - 1} "
                    f"ends ({samples[i - 1]['t'][-1]} s); expected times going on"
                )
    except ValueError as exc:
        raise SolutionFileError(f"{path}: {exc}") from None
    if not isinstance(data.get("solution"), str) or not data["solution"]:
        raise SolutionFileError(f"{path}: no 'solution' path; expected the simulated solution")
    if "robot" in data and not isinstance(data["robot"], str):
        raise SolutionFileError(f"{path}: 'robot' = {data['robot']!r}; expected a robot name")
    if data.get("robot_model") is not None:
        from ..model.identity import check_record

        try:
            data["robot_model"] = check_record(data["robot_model"], "'robot_model'")
        except RabbitPinError as exc:
            raise SolutionFileError(f"{path}: {exc}") from None
    sha = data.get("solution_sha256")
    if sha is not None and not (isinstance(sha, str) and len(sha) == 64):
        raise SolutionFileError(f"{path}: 'solution_sha256' = {sha!r}; expected 64 hex digits")
    return data, (path.parent / data["solution"]).resolve()


def check_simulated_solution(data: dict, solution_path: Path, sol, where: Path) -> None:
    """The solution a simulation (``data`` from :func:`read_simulation`) points at is the one
    it simulated: the same file content (when recorded) and the same robot.

    Raises
    ------
    SolutionFileError
        The solution file changed since the simulation.
    RobotMismatchError
        The simulation's robot is not the solution's (naming both).
    """
    from ..errors import RobotMismatchError
    from ..model.identity import describe
    from ..outputs import file_digest

    sha = data.get("solution_sha256")
    target = _solution_file(Path(solution_path))
    if sha is not None and target.is_file() and file_digest(target)["sha256"] != sha:
        raise SolutionFileError(
            f"{where}: simulated another version of {target} (the file changed since); "
            "expected the solution it simulated: run rabbit-pin simulate again"
        )
    mine, theirs = data.get("robot_model"), sol.robot_model
    if mine is not None and theirs is not None and mine["fingerprint"] != theirs["fingerprint"]:
        raise RobotMismatchError(
            f"{where}: simulated robot {describe(mine)}, but its solution {target} was solved "
            f"for robot {describe(theirs)}; expected the same robot"
        )
    if mine is None and "robot" in data and data["robot"] != sol.robot:
        raise RobotMismatchError(
            f"{where}: simulated robot {data['robot']!r}, but its solution {target} was solved "
            f"for robot {sol.robot!r}; expected the same robot"
        )
