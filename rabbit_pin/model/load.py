"""Loaders: a built-in robot, any URDF of a planar point-foot biped, or a robot spec file."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

from ..errors import RabbitPinError, RobotMismatchError, URDFError
from .biped import Biped
from .identity import describe, describe_robot
from .spec import BUILTIN_ROBOTS, KNEE_DIRECTIONS, check_arguments, rabbit_urdf_path, resolve_spec


def load_biped(
    source: str | Path = "rabbit",
    legs: Mapping[str, tuple[str, str, str]] | None = None,
    head_frame: str | None = None,
    lock: Mapping[str, float] | None = None,
    spec: str | Path | Mapping | None = None,
) -> Biped:
    """Load a planar point-foot biped: a built-in robot, any URDF, or a robot spec file.

    Parameters
    ----------
    source : str or path
        ``"rabbit"``, ``"bolt"`` (example-robot-data's Bolt, hip abduction locked at 0), the
        path of a URDF, or the path of a spec TOML (``*.toml``, see :mod:`rabbit_pin.spec`).
    legs : {"left": (hip, knee, foot_frame), "right": (...)}, optional
        Names in the URDF; found automatically when omitted (two revolute chains of two joints
        below the root link, each with one link fixed to the tibia as the foot).
    head_frame : str, optional
        The frame at the top of the torso; by default a fixed child of the root named "head",
        else the torso COM gives the torso's direction.
    lock : {joint: angle [rad]}, optional
        Revolute joints held fixed (e.g. hip abduction), removed with ``pin.buildReducedModel``.
    spec : path of a spec TOML, or its content as a mapping, optional
        Legs, head frame, locks and limit defaults; the keyword arguments above override it.

    Raises
    ------
    URDFError subclasses, naming the file, element and value; RobotSpecError for a bad spec.
    """
    legs, head_frame, lock = check_arguments(legs, head_frame, lock)
    rs = resolve_spec(source, spec)
    if legs is not None:
        rs = replace(rs, legs=legs)
    if head_frame is not None:
        rs = replace(rs, head_frame=head_frame)
    if lock is not None:
        rs = replace(rs, lock={**rs.lock, **dict(lock)})
    return Biped(
        rs.urdf,
        rs.legs,
        rs.head_frame,
        lock=rs.lock,
        name=rs.name,
        limit_defaults=rs.limits,
        knee_direction=KNEE_DIRECTIONS[rs.knee or "forward"],
        spec_source=rs.source,
        motors=rs.motors,
    )


def load_rabbit(urdf_path: str | Path | None = None) -> Biped:
    """RABBIT from ``models/rabbit.urdf`` (the paper's Table 1), or a RABBIT-like URDF."""
    if urdf_path is None:
        return Biped(rabbit_urdf_path(), name="rabbit")
    return Biped(urdf_path)


def _from_record(record: Mapping) -> Biped:
    limits = dict(record["limit_defaults"])
    if isinstance(limits.get("knee"), list):
        limits["knee"] = tuple(limits["knee"])
    return Biped(
        record["urdf"],
        {side: tuple(names) for side, names in record["legs"].items()},
        record["head_frame"],
        lock=dict(record["lock"]),
        name=record["name"],
        limit_defaults=limits,
        knee_direction=float(record["knee_direction"]),
        spec_source=record["spec_source"],
    )


def load_recorded(record: Mapping, where: str = "the solution") -> Biped:
    """The robot a file records (:func:`~rabbit_pin.model.identity.robot_record`, checked by
    :func:`~rabbit_pin.model.identity.check_record`), built again from its own URDF with its
    legs, head frame, locks and spec defaults, with the recorded fingerprint. If that URDF is
    gone or changed, the built-in robot of the recorded name is taken if it has the
    fingerprint (a file moved to another machine).

    Raises
    ------
    RobotMismatchError
        Naming ``where`` (the file), the recorded robot and what was found instead.
    """
    try:
        found = _from_record(record)
    except URDFError as exc:
        problem = f"its URDF cannot be loaded now ({exc})"
    else:
        if found.fingerprint == record["fingerprint"]:
            return found
        problem = f"that URDF now describes robot {describe_robot(found)}"
    if record["name"] in BUILTIN_ROBOTS:
        try:
            builtin = load_biped(record["name"])
        except RabbitPinError:
            builtin = None
        if builtin is not None and builtin.fingerprint == record["fingerprint"]:
            return builtin
    raise RobotMismatchError(
        f"{where}: the solution was solved for robot {describe(record)}, but {problem}; "
        "expected that robot (restore its URDF, or pass it: --robot URDF_OR_SPEC)"
    )
