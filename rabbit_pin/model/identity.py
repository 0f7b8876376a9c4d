"""What identifies a robot: a fingerprint of its physics, and the record a file keeps of it.

A solution (or a simulation) is only meaningful for the robot it was computed for. Its name says
little (a RABBIT with a 30 kg torso may still be ``<robot name="rabbit">``), and its URDF path
even less (a copied URDF is the same robot). :func:`fingerprint` hashes what the dynamics and the
paper's coordinates are made of:

* every joint of the planar Pinocchio model (after the locked joints are removed): its name,
  type, parent and placement, and the inertia of the body it carries (mass, centre of mass,
  rotational inertia);
* every frame (the feet, the head): name, parent joint and placement;
* the URDF's joint limits, the locked joints and their angles, which joints and frames make
  each leg, the head frame, and gravity.

Not in it: the file path, the robot's name, its visual meshes, the spec's default limits of
the problem (a solution records its own limits) and the knees' preferred bending (the initial
guess only). Numbers are rounded to 12 significant digits, so that the same URDF parsed on
another machine gives the same fingerprint.

:func:`robot_record` is what ``solution.json`` and ``simulation.json`` store under
``"robot_model"``: the name, the fingerprint, and how the robot was built (the URDF path, legs,
head frame, locks, spec defaults), so that :func:`rabbit_pin.model.load.load_recorded` builds
the same robot again from its own URDF, not a built-in one of the same name;
:func:`compare_robot` refuses another robot.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import RabbitPinError, RobotMismatchError

if TYPE_CHECKING:  # pragma: no cover
    from .biped import Biped

#: The prefix of :func:`fingerprint`'s value (the hash and the content's version).
FINGERPRINT_PREFIX = "robot/1:sha256:"
FINGERPRINT_PATTERN = re.compile(r"^robot/1:sha256:[0-9a-f]{64}$")
#: The keys of :func:`robot_record`.
RECORD_KEYS = (
    "name",
    "model_name",
    "fingerprint",
    "urdf",
    "legs",
    "head_frame",
    "lock",
    "knee_direction",
    "limit_defaults",
    "spec_source",
)


def _num(x: float) -> float:
    """``x`` rounded to 12 significant digits (and -0.0 as 0.0), for a portable hash."""
    v = float(f"{float(x):.12g}")
    return 0.0 if v == 0.0 else v


def _nums(a) -> list[float]:
    return [_num(v) for v in np.asarray(a, dtype=float).ravel()]


def _se3(m) -> list[float]:
    return _nums(m.rotation) + _nums(m.translation)


def physical_content(robot: Biped) -> dict:
    """What :func:`fingerprint` hashes (see the module docstring), as plain JSON values."""
    model = robot.model
    joints = []
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        joints.append(
            {
                "name": model.names[j],
                "type": model.joints[j].shortname(),
                "parent": int(model.parents[j]),
                "placement": _se3(model.jointPlacements[j]),
                "mass": _num(inertia.mass),
                "com": _nums(inertia.lever),
                "inertia": _nums(inertia.inertia),
            }
        )
    frames = [
        {"name": f.name, "joint": int(f.parentJoint), "placement": _se3(f.placement)}
        for f in model.frames
    ]
    limits = {
        name: [_num(lim.lower), _num(lim.upper), _num(lim.effort), _num(lim.velocity)]
        for name, lim in sorted(robot.joint_limits.items())
    }
    return {
        "joints": joints,
        "frames": frames,
        "gravity": _nums(model.gravity.linear),
        "limits": limits,
        "lock": {k: _num(v) for k, v in sorted(robot.lock.items())},
        "legs": {
            side: [leg.hip_joint, leg.knee_joint, leg.foot_frame]
            for side, leg in sorted(robot.legs.items())
        },
        "head_frame": robot.head_frame,
    }


def fingerprint(robot: Biped) -> str:
    """The robot's physical fingerprint: ``"robot/1:sha256:<64 hex digits>"``."""
    text = json.dumps(physical_content(robot), sort_keys=True, separators=(",", ":"))
    return FINGERPRINT_PREFIX + hashlib.sha256(text.encode("utf-8")).hexdigest()


def robot_record(robot: Biped) -> dict:
    """What a file records of the robot it was made for (:data:`RECORD_KEYS`)."""
    limits = {k: (list(v) if isinstance(v, tuple) else v) for k, v in robot.limit_defaults.items()}
    return {
        "name": robot.name,
        "model_name": robot.model.name,
        "fingerprint": robot.fingerprint,
        "urdf": str(Path(robot.urdf_path).resolve()),
        "legs": {
            side: [leg.hip_joint, leg.knee_joint, leg.foot_frame]
            for side, leg in sorted(robot.legs.items())
        },
        "head_frame": robot.head_frame,
        "lock": dict(sorted(robot.lock.items())),
        "knee_direction": robot.knee_direction,
        "limit_defaults": limits,
        "spec_source": robot.spec_source,
    }


def describe(record: Mapping | None, fallback: str = "robot") -> str:
    """A robot as one short phrase for messages: name, URDF and fingerprint's first digits."""
    if not record:
        return repr(fallback)
    tail = str(record.get("fingerprint", ""))[len(FINGERPRINT_PREFIX) :][:12]
    return f"{record.get('name')!r} ({record.get('urdf')}, fingerprint {tail})"


def describe_robot(robot: Biped) -> str:
    """:func:`describe` of a loaded robot."""
    return describe({"name": robot.name, "urdf": robot.urdf_path, "fingerprint": robot.fingerprint})


def check_record(record: object, where: str) -> dict:
    """A robot record read from a file, checked field by field.

    Raises
    ------
    RabbitPinError
        Naming ``where`` (the file and field), the key, the value and what was expected; the
        caller turns it into its file's error.
    """
    if not isinstance(record, Mapping):
        raise RabbitPinError(f"{where} = {record!r}; expected an object with {RECORD_KEYS}")
    missing = [k for k in RECORD_KEYS if k not in record]
    if missing:
        raise RabbitPinError(f"{where} lacks {missing}; expected the keys {RECORD_KEYS}")
    out = dict(record)
    for key in ("name", "model_name", "urdf", "spec_source"):
        if not isinstance(out[key], str) or not out[key]:
            raise RabbitPinError(f"{where}.{key} = {out[key]!r}; expected a non-empty string")
    fp = out["fingerprint"]
    if not isinstance(fp, str) or not FINGERPRINT_PATTERN.match(fp):
        raise RabbitPinError(
            f"{where}.fingerprint = {fp!r}; expected '{FINGERPRINT_PREFIX}' and 64 hex digits"
        )
    legs = out["legs"]
    if (
        not isinstance(legs, Mapping)
        or set(legs) != {"left", "right"}
        or not all(
            isinstance(v, list) and len(v) == 3 and all(isinstance(n, str) for n in v)
            for v in legs.values()
        )
    ):
        raise RabbitPinError(
            f"{where}.legs = {legs!r}; expected {{'left': [hip, knee, foot], 'right': [...]}}"
        )
    if out["head_frame"] is not None and not isinstance(out["head_frame"], str):
        raise RabbitPinError(f"{where}.head_frame = {out['head_frame']!r}; expected a frame name")
    lock = out["lock"]
    if not isinstance(lock, Mapping) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        for v in lock.values()
    ):
        raise RabbitPinError(f"{where}.lock = {lock!r}; expected {{joint: finite angle [rad]}}")
    if out["knee_direction"] not in (1.0, -1.0) or isinstance(out["knee_direction"], bool):
        raise RabbitPinError(
            f"{where}.knee_direction = {out['knee_direction']!r}; expected 1.0 or -1.0"
        )
    if not isinstance(out["limit_defaults"], Mapping):
        raise RabbitPinError(
            f"{where}.limit_defaults = {out['limit_defaults']!r}; expected an object"
        )
    return out


def compare_robot(
    record: Mapping | None, name: str, robot: Biped, source: str | None, what: str = "this"
) -> str | None:
    """Refuse ``robot`` for a solution of the robot ``record`` (its fingerprint) or, without a
    record, of the model ``name``; ``source``: the solution's file, if it was read from one.

    Returns
    -------
    str or None
        A note when a solution read from a file could only be compared by name.

    Raises
    ------
    RobotMismatchError
        Naming both robots.
    """
    where = f"{source}: " if source else ""
    if record is not None:
        if record["fingerprint"] == robot.fingerprint:
            return None
        raise RobotMismatchError(
            f"{where}{what} solution was solved for robot {describe(record)}, not for robot "
            f"{describe_robot(robot)}: another robot's physics; expected the same robot"
        )
    if robot.model.name != name:
        raise RobotMismatchError(
            f"{where}{what} solution was solved for robot {name!r}, not for robot "
            f"{robot.model.name!r} ({robot.urdf_path}); expected the same robot"
        )
    if source is None:  # in memory, not yet given its robot: nothing more to check
        return None
    return (
        f"{where}{what} solution records no robot fingerprint (written by an older rabbit_pin); "
        f"robot {name!r} ({robot.urdf_path}) is taken by its name, unverified"
    )
