"""``simulation.json``: a simulated climb saved for the viewer, and read back."""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import SolutionFileError

SIMULATION_FORMAT = "rabbit_pin.simulation/1"


def write_simulation(path: str | Path, robot_name: str, reports, samples, extra: dict) -> Path:
    """Write ``simulation.json`` (``path`` may be a directory). ``extra["solution"]``, the
    solution file simulated, is stored relative to the simulation file's folder."""
    from ..outputs import check_output_dir, check_output_file
    from ..solution import write_atomically

    path = Path(path)
    if path.suffix == ".json" and not path.is_dir():
        check_output_file(path, "simulation.json", (".json",))
    else:
        path = check_output_dir(path, "simulation.json") / "simulation.json"
    extra = dict(extra)
    if "solution" in extra:
        where = Path(extra["solution"]).resolve()
        extra["solution"] = os.path.relpath(where, path.parent.resolve())
    data = {
        "format": SIMULATION_FORMAT,
        "robot": robot_name,
        "steps": [r.__dict__ | {"ok": r.ok} for r in reports],
        "samples": samples,
        **extra,
    }
    return write_atomically(path, json.dumps(data, indent=1, default=float))


def read_simulation(path: str | Path) -> tuple[dict, Path]:
    """A ``simulation.json`` (or the directory holding one) and the solution file it simulated.

    Raises
    ------
    SolutionFileError
        If it is missing, not JSON, or lacks the fields the viewer needs.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "simulation.json"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise SolutionFileError(
            f"{path}: no such file; expected a simulation.json (rabbit-pin simulate DIR)"
        ) from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise SolutionFileError(f"{path}: not a readable simulation ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != SIMULATION_FORMAT:
        raise SolutionFileError(f"{path}: not a rabbit_pin simulation (format {SIMULATION_FORMAT})")
    samples = data.get("samples")
    keys = ("t", "q", "stance", "foot")
    if (
        not isinstance(samples, list)
        or not samples
        or not all(isinstance(s, dict) and all(k in s for k in keys) for s in samples)
    ):
        raise SolutionFileError(
            f"{path}: 'samples' is missing or malformed; expected a list of steps with {keys}"
        )
    if not isinstance(data.get("solution"), str):
        raise SolutionFileError(f"{path}: no 'solution' path; expected the simulated solution")
    return data, (path.parent / data["solution"]).resolve()
