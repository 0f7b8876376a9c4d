"""Robot specs: the URDF, its hip and knee joints, its foot frames, the joints to lock.

A spec is a small TOML file (or the same as keyword arguments of :func:`rabbit_pin.load_biped`)::

    urdf = "bolt.urdf"              # relative to the spec file (optional if given separately)
    head_frame = "head"             # optional: the frame at the top of the torso
    knee = "backward"               # optional: the way the knees bend ("forward": human-like)

    [legs.left]                     # optional: found automatically when omitted
    hip = "FL_HFE"
    knee = "FL_KFE"
    foot = "FL_FOOT"

    [legs.right]
    hip = "FR_HFE"
    knee = "FR_KFE"
    foot = "FR_FOOT"

    [lock]                          # revolute joints to hold at an angle [rad]
    FL_HAA = 0.0
    FR_HAA = 0.0

    [limits]                        # defaults of the problem's Limits for this robot
    normal_force = 0.3
    tau_v = 0.01

    [motors.FL_KFE]                 # optional: the motor model (:mod:`rabbit_pin.model.motors`)
    gear_ratio = 9.0                # one table per hip and knee joint
    ...

Built-in robots: ``"rabbit"`` (the package's ``models/rabbit.urdf``) and ``"bolt"`` (ODRI's
Bolt from the installed example-robot-data distribution, its hip abduction joints locked).
"""

from __future__ import annotations

import importlib.resources
import math
import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import RobotSpecError
from .motors import Motors, motors_from_table

BUILTIN_ROBOTS = ("rabbit", "bolt")
LEG_KEYS = ("hip", "knee", "foot")
SPEC_KEYS = ("urdf", "head_frame", "knee", "legs", "lock", "limits", "motors")
KNEE_DIRECTIONS = {"forward": 1.0, "backward": -1.0}
#: Path of Bolt's URDF inside the example-robot-data distribution (6.0.0 ships no Python module).
BOLT_URDF = "share/example-robot-data/robots/bolt_description/robots/bolt.urdf"


@dataclass(frozen=True)
class RobotSpec:
    """What :func:`rabbit_pin.load_biped` needs besides the URDF's own content.

    Attributes
    ----------
    urdf : pathlib.Path or None
    name : str
        A short name (built-in name, or the spec/URDF file stem).
    legs : {"left": (hip, knee, foot), "right": (...)} or None
        None: found automatically.
    head_frame : str or None
    knee : str
        "forward" (human-like, paper knee flexions q2, q5 >= 0) or "backward" (q2, q5 <= 0):
        the way the boundary configurations and the initial guess bend the knees.
    lock : dict joint -> angle [rad]
    limits : dict
        Defaults for :class:`~rabbit_pin.problem.Limits` fields.
    motors : Motors or None
        The motor model (the spec's ``[motors]``); None: no motor data.
    source : str
        Where the spec came from (file path or "built-in").
    """

    urdf: Path | None
    name: str
    legs: dict[str, tuple[str, str, str]] | None = None
    head_frame: str | None = None
    knee: str | None = None
    lock: dict[str, float] = field(default_factory=dict)
    limits: dict = field(default_factory=dict)
    source: str = "arguments"
    motors: Motors | None = None


def rabbit_urdf_path() -> Path:
    """The RABBIT URDF shipped with the package (or, in a source checkout, ``models/``)."""
    packaged = importlib.resources.files("rabbit_pin") / "models" / "rabbit.urdf"
    if packaged.is_file():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[2] / "models" / "rabbit.urdf"


def bolt_urdf_path() -> Path:
    """Bolt's URDF in the installed example-robot-data distribution.

    Raises
    ------
    RobotSpecError
        If example-robot-data is not installed or has no Bolt.
    """
    import importlib.metadata

    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise RobotSpecError(
            "bolt", "example-robot-data is not installed; pip install example-robot-data"
        ) from None
    for f in dist.files or ():
        if str(f).replace("\\", "/").endswith(BOLT_URDF):
            path = Path(str(dist.locate_file(f)))
            if path.is_file():
                return path
    raise RobotSpecError(
        "bolt",
        f"example-robot-data {dist.version} has no file ending in {BOLT_URDF}; expected Bolt's "
        "URDF there (pip install 'example-robot-data>=4')",
    )


def builtin_spec(name: str) -> RobotSpec:
    """The spec of a built-in robot, ``"rabbit"`` or ``"bolt"``."""
    if name == "rabbit":
        return RobotSpec(urdf=rabbit_urdf_path(), name="rabbit", source="built-in")
    if name == "bolt":
        legs = {
            "left": ("FL_HFE", "FL_KFE", "FL_FOOT"),
            "right": ("FR_HFE", "FR_KFE", "FR_FOOT"),
        }
        return RobotSpec(
            urdf=bolt_urdf_path(),
            name="bolt",
            legs=legs,
            knee="backward",  # as on the robot (its SRDF's standing pose: KFE = -pi/2)
            lock={"FL_HAA": 0.0, "FR_HAA": 0.0},
            # RABBIT's 10 N and 1 N m scaled to Bolt's weight (12.3 N vs 392 N) and size; its
            # knees kept bent the robot's way (the URDF's +-10 rad range does not).
            limits={"normal_force": 0.3, "tau_v": 0.01, "knee": (-2.6, 0.0)},
            source="built-in",
        )
    raise RobotSpecError(name, f"no built-in robot {name!r}; expected one of {BUILTIN_ROBOTS}")


def _load_toml(path: Path) -> dict:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        try:
            import tomli as tomllib
        except ImportError:
            raise RobotSpecError(
                path, "reading TOML on Python 3.10 needs: pip install tomli"
            ) from None
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise RobotSpecError(path, "no such file; expected a robot spec (TOML)") from None
    except OSError as exc:
        raise RobotSpecError(path, f"cannot be read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise RobotSpecError(path, f"not valid TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise RobotSpecError(path, f"not a text file (TOML must be UTF-8: {exc})") from None


def spec_from_dict(d: Mapping, source: str, base_dir: Path | None = None) -> RobotSpec:
    """Validate a spec given as a mapping (the parsed TOML)."""
    unknown = sorted(set(d) - set(SPEC_KEYS))
    if unknown:
        raise RobotSpecError(source, f"unknown keys {unknown}; expected some of {SPEC_KEYS}")
    urdf = d.get("urdf")
    if urdf is not None:
        if not isinstance(urdf, str):
            raise RobotSpecError(source, f"urdf = {urdf!r}; expected a file path (string)")
        urdf = Path(urdf)
        if not urdf.is_absolute() and base_dir is not None:
            urdf = base_dir / urdf
    head = d.get("head_frame")
    if head is not None and not isinstance(head, str):
        raise RobotSpecError(source, f"head_frame = {head!r}; expected a frame name (string)")
    knee = d.get("knee")
    if knee is not None and knee not in KNEE_DIRECTIONS:
        raise RobotSpecError(source, f"knee = {knee!r}; expected one of {tuple(KNEE_DIRECTIONS)}")
    legs = None
    if "legs" in d:
        raw = d["legs"]
        if not isinstance(raw, Mapping) or set(raw) != {"left", "right"}:
            got = sorted(raw) if isinstance(raw, Mapping) else raw
            raise RobotSpecError(
                source, f"[legs] has {got!r}; expected exactly the tables [legs.left], [legs.right]"
            )
        legs = {}
        for side in ("left", "right"):
            leg = raw[side]
            if not isinstance(leg, Mapping) or set(leg) != set(LEG_KEYS):
                got = sorted(leg) if isinstance(leg, Mapping) else leg
                raise RobotSpecError(
                    source, f"[legs.{side}] has {got!r}; expected the keys {list(LEG_KEYS)}"
                )
            names = tuple(leg[k] for k in LEG_KEYS)
            for k, v in zip(LEG_KEYS, names, strict=True):
                if not isinstance(v, str):
                    raise RobotSpecError(
                        source, f"[legs.{side}] {k} = {v!r}; expected a joint or frame name"
                    )
            legs[side] = names
    lock = {}
    if not isinstance(d.get("lock", {}), Mapping):
        raise RobotSpecError(source, f"[lock] = {d['lock']!r}; expected a table joint = angle")
    for joint, value in dict(d.get("lock", {})).items():
        if (
            isinstance(value, bool)
            or not isinstance(value, (int, float))
            or not math.isfinite(value)
        ):
            raise RobotSpecError(
                source, f"[lock] {joint} = {value!r}; expected a finite angle in rad"
            )
        lock[str(joint)] = float(value)
    limits = d.get("limits", {})
    if not isinstance(limits, Mapping):
        raise RobotSpecError(source, f"[limits] = {limits!r}; expected a table of limit values")
    limits = {str(k): _limit_value(source, str(k), v) for k, v in limits.items()}
    return RobotSpec(
        urdf=urdf,
        name=Path(source).stem if source not in ("arguments",) else "robot",
        legs=legs,
        head_frame=head,
        knee=knee,
        lock=lock,
        limits=limits,
        source=source,
        motors=None if d.get("motors") is None else motors_from_table(d["motors"], source),
    )


def _number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def _limit_value(source: str, key: str, value):
    """A ``[limits]`` value: a finite number, or for ``knee`` a pair of them (the range of the
    knee flexions [rad]); the values themselves are checked by the problem's Limits."""
    if key == "knee":
        if value is None:
            return None
        if (
            isinstance(value, (str, bytes, Mapping))
            or not isinstance(value, (list, tuple))
            or len(value) != 2
            or not all(_number(v) for v in value)
        ):
            raise RobotSpecError(
                source,
                f"[limits] knee = {value!r}; expected [lower, upper], two finite knee flexions "
                "in rad",
            )
        return (float(value[0]), float(value[1]))
    if not _number(value):
        raise RobotSpecError(source, f"[limits] {key} = {value!r}; expected a finite number")
    return value


def check_arguments(
    legs: Mapping | None, head_frame: str | None, lock: Mapping | None
) -> tuple[dict | None, str | None, dict | None]:
    """:func:`rabbit_pin.load_biped`'s ``legs`` (side -> (hip, knee, foot) names),
    ``head_frame`` and ``lock`` (joint -> finite angle), normalized.

    Raises
    ------
    RobotSpecError
        Naming the argument, what it holds and what was expected.
    """
    where = "load_biped arguments"
    if legs is not None:
        if not isinstance(legs, Mapping) or set(legs) != {"left", "right"}:
            got = sorted(legs) if isinstance(legs, Mapping) else legs
            raise RobotSpecError(
                where, f"legs = {got!r}; expected {{'left': (hip, knee, foot), 'right': (...)}}"
            )
        out = {}
        for side, names in legs.items():
            if isinstance(names, (str, bytes)) or not isinstance(names, (list, tuple)):
                names = None
            if names is None or len(names) != 3 or not all(isinstance(n, str) for n in names):
                raise RobotSpecError(
                    where, f"legs[{side!r}] = {legs[side]!r}; expected (hip, knee, foot) names"
                )
            out[side] = tuple(names)
        legs = out
    if head_frame is not None and not isinstance(head_frame, str):
        raise RobotSpecError(where, f"head_frame = {head_frame!r}; expected a frame name")
    if lock is not None:
        if not isinstance(lock, Mapping):
            raise RobotSpecError(where, f"lock = {lock!r}; expected a mapping joint -> angle")
        lock = spec_from_dict({"lock": dict(lock)}, where).lock
    return legs, head_frame, lock


def read_spec(path: str | Path) -> RobotSpec:
    """Read a robot spec TOML file (see the module docstring)."""
    path = Path(path)
    return spec_from_dict(_load_toml(path), str(path), path.resolve().parent)


def resolve_spec(source: str | Path, spec: str | Path | Mapping | RobotSpec | None) -> RobotSpec:
    """The spec for ``source`` (built-in name, URDF path or spec TOML path) and an optional spec.

    A spec given separately adds to (and overrides) the source's legs, head, locks and limits;
    its ``urdf`` is ignored: ``source`` names the robot.
    """
    if not isinstance(source, (str, os.PathLike)):
        raise TypeError(
            f"source={source!r}; expected a built-in robot name {BUILTIN_ROBOTS}, a URDF path or "
            "a robot spec TOML path"
        )
    if spec is not None and not isinstance(spec, (str, os.PathLike, Mapping, RobotSpec)):
        raise TypeError(f"spec={spec!r}; expected a spec TOML path, a mapping or None")
    src = str(source)
    if not src.strip():
        raise RobotSpecError(
            repr(src), f"an empty robot name; expected one of {BUILTIN_ROBOTS} or a path"
        )
    if src in BUILTIN_ROBOTS:
        base = builtin_spec(src)
    elif src.lower().endswith(".toml"):
        base = read_spec(src)
        if base.urdf is None:
            raise RobotSpecError(src, "no urdf = ...; expected the path of the robot's URDF")
    else:
        base = RobotSpec(urdf=Path(src), name=Path(src).stem, source=src)
    if spec is None:
        return base
    if isinstance(spec, RobotSpec):
        extra = spec
    elif isinstance(spec, Mapping):
        extra = spec_from_dict(spec, "arguments")
    else:
        extra = read_spec(spec)
    return RobotSpec(
        urdf=base.urdf,  # the source names the URDF
        name=base.name,
        legs=extra.legs if extra.legs is not None else base.legs,
        head_frame=extra.head_frame if extra.head_frame is not None else base.head_frame,
        knee=extra.knee if extra.knee is not None else base.knee,
        lock={**base.lock, **extra.lock},
        limits={**base.limits, **extra.limits},
        source=extra.source,
        motors=extra.motors if extra.motors is not None else base.motors,
    )
