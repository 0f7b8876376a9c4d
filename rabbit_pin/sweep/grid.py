"""The grid of a sweep: its axes, the points and their warm-start chains, their folders."""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidArgumentError
from ..problem import ClimbProblem, Limits
from ..stairs import Stairs

AXES = ("rise", "tread", "duration", "mu")
#: The largest grid a sweep accepts (each point is a solve of seconds to minutes).
MAX_POINTS = 10_000
DEFAULTS = {"rise": 0.2, "tread": 0.4, "duration": 0.5, "mu": 0.69}


def parse_range(text: str, name: str) -> list[float]:
    """``"a:b:n"`` -> n values from a to b (inclusive); ``"a"`` -> [a]. At most
    :data:`MAX_POINTS` values (the grid is bounded before it is built)."""
    parts = str(text).split(":")
    try:
        if len(parts) == 1:
            values = [float(parts[0])]
        elif len(parts) == 3:
            count = int(parts[2])
            if count < 1:
                raise ValueError
            if count > MAX_POINTS:
                raise OverflowError(count)
            values = np.linspace(float(parts[0]), float(parts[1]), count).tolist()
        else:
            raise ValueError
    except ValueError:
        raise InvalidArgumentError(
            f"--{name} {text!r}: expected a value or start:stop:count (count >= 1)"
        ) from None
    except OverflowError:
        raise InvalidArgumentError(
            f"--{name} {text!r}: {parts[2]} values; a sweep has at most {MAX_POINTS} points"
        ) from None
    if not all(math.isfinite(v) for v in values):
        raise InvalidArgumentError(f"--{name} {text!r}: values must be finite")
    return [float(f"{v:.12g}") for v in values]  # linspace's last digits: 12 significant


def parse_axes(text: str | None) -> tuple[str, str] | None:
    """``"rise,duration"`` -> the two axes of the atlas map (None: the varied ones)."""
    if text is None:
        return None
    axes = tuple(a.strip() for a in str(text).split(","))
    if len(axes) != 2 or any(a not in AXES for a in axes) or axes[0] == axes[1]:
        raise InvalidArgumentError(
            f"--axes {text!r}: expected two of {AXES}, not the same one twice, e.g. rise,duration"
        )
    return axes


@dataclass(frozen=True)
class SweepSpec:
    """The grid and the solve settings shared by every point."""

    axes: dict = field(default_factory=lambda: {k: [v] for k, v in DEFAULTS.items()})
    robot: str = "rabbit"
    solver: str = "trust-constr"
    samples: int = 41
    dense_factor: int = 10
    maxiter: int = 3000
    timeout: float = 300.0  # wall-time limit per point [s]
    periodic: bool = False  # every point's step repeats through the impact
    free_posture: bool = False  # every point's posture is optimized (ClimbProblem.free_posture)
    degree: int = 4

    def __post_init__(self) -> None:
        from ..solver import SOLVERS

        if not isinstance(self.axes, Mapping):
            raise TypeError(f"axes={self.axes!r}; expected a dict axis -> list of values")
        axes = {}
        for k, values in self.axes.items():
            if k not in AXES:
                raise InvalidArgumentError(f"unknown sweep axis {k!r}; expected one of {AXES}")
            axes[k] = _axis_values(k, values)
        object.__setattr__(self, "axes", axes)
        if not isinstance(self.robot, (str, os.PathLike)):
            raise TypeError(
                f"robot={self.robot!r}; expected a robot name, URDF or spec path (a string)"
            )
        object.__setattr__(self, "robot", str(self.robot))
        if self.solver not in SOLVERS:
            raise InvalidArgumentError(f"solver={self.solver!r}; expected one of {tuple(SOLVERS)}")
        t = self.timeout
        if isinstance(t, bool) or not isinstance(t, numbers.Real) or not (0 < t < math.inf):
            raise InvalidArgumentError(f"timeout={t!r}; expected a finite number of seconds > 0")
        for name in ("periodic", "free_posture"):
            if not isinstance(getattr(self, name), bool):
                value = getattr(self, name)
                raise InvalidArgumentError(f"{name}={value!r}; expected True or False")
        for name, low in (("samples", 3), ("dense_factor", 1), ("maxiter", 1), ("degree", 2)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise InvalidArgumentError(f"{name}={v!r}; expected an integer >= {low}")
        n = math.prod(len(self.values(a)) for a in AXES)
        if n > MAX_POINTS:
            sizes = " x ".join(f"{len(self.values(a))} {a}" for a in AXES)
            raise InvalidArgumentError(
                f"the grid has {n} points ({sizes}); a sweep has at most {MAX_POINTS}: split it "
                "into several sweeps or use fewer values per axis"
            )
        for a in AXES:
            values = self.values(a)
            keys = [round(v, 9) for v in values]  # as point_key tells points apart
            if len(set(keys)) < len(keys):
                twice = sorted({v for v, k in zip(values, keys, strict=True) if keys.count(k) > 1})
                raise InvalidArgumentError(
                    f"sweep axis {a!r} has {twice} more than once; expected distinct values "
                    "(each point is solved once)"
                )
        ClimbProblem(samples=self.samples, dense_factor=self.dense_factor)  # the sizes climb takes
        # the values a step cannot have, refused as climb refuses them
        for axis, build in (
            ("duration", lambda v: ClimbProblem(duration=v)),
            ("tread", lambda v: Stairs(tread=v)),
            ("mu", lambda v: Limits(mu=v)),
        ):
            for v in self.values(axis):
                _refused_as(axis, v, build)

    def values(self, axis: str) -> list[float]:
        return list(self.axes.get(axis, [DEFAULTS[axis]]))

    def points(self) -> list[dict]:
        """Every grid point, in grid order (rise, tread, duration, mu; last fastest)."""
        grids = np.meshgrid(*(self.values(a) for a in AXES), indexing="ij")
        return [
            {a: float(g.flat[i]) for a, g in zip(AXES, grids, strict=True)}
            for i in range(grids[0].size)
        ]

    def chains(self) -> list[list[dict]]:
        """Points sharing stairs and mu, in increasing duration (the warm-start order)."""
        out: dict[tuple, list[dict]] = {}
        for p in self.points():
            out.setdefault((p["rise"], p["tread"], p["mu"]), []).append(p)
        return [sorted(c, key=lambda p: p["duration"]) for c in out.values()]

    def settings(self) -> dict:
        return {
            "robot": self.robot,
            "solver": self.solver,
            "samples": self.samples,
            "dense_factor": self.dense_factor,
            "maxiter": self.maxiter,
            "timeout": self.timeout,
            # newer settings only when set: a sweep written before them resumes as it was
            **{k: getattr(self, k) for k, v in STEP_SETTINGS.items() if getattr(self, k) != v},
        }


#: Settings of every point's step with their defaults (saved only when they differ).
STEP_SETTINGS = {"periodic": False, "free_posture": False, "degree": 4}


def _axis_values(axis: str, values) -> list[float]:
    """An axis' values as a list of finite floats (a list, tuple or array of numbers)."""
    if isinstance(values, (str, bytes, Mapping)) or not isinstance(values, Iterable):
        raise InvalidArgumentError(
            f"sweep axis {axis!r} = {values!r}; expected a list of numbers, e.g. [0.1, 0.2] "
            "(parse_range('0.1:0.2:2', axis) reads a range)"
        )
    if hasattr(values, "__len__") and len(values) > MAX_POINTS:
        raise InvalidArgumentError(
            f"sweep axis {axis!r} has {len(values)} values; a sweep has at most {MAX_POINTS} points"
        )
    out = []
    for v in values:
        if (
            isinstance(v, (bool, np.bool_))
            or not isinstance(v, numbers.Real)
            or not math.isfinite(v)
        ):
            raise InvalidArgumentError(f"sweep axis {axis!r} has {v!r}; expected finite numbers")
        out.append(float(v))
    if not out:
        raise InvalidArgumentError(f"sweep axis {axis!r} has no values")
    return out


def _refused_as(axis: str, value: float, build) -> None:
    """``build(value)`` (the problem's own check of that value), its refusal naming the axis."""
    try:
        build(value)
    except InvalidArgumentError as exc:
        raise InvalidArgumentError(f"sweep axis {axis!r} has {value:g}: {exc}") from None


def point_key(p: dict) -> tuple:
    return tuple(round(float(p[a]), 9) for a in AXES)


def point_dir(p: dict) -> str:
    """Folder of a point's ``solution.json`` inside the sweep's directory: ``points/<key>``."""
    return "points/" + "_".join(f"{a}{v!r}" for a, v in zip(AXES, point_key(p), strict=True))


def neighbour_start(out, row: dict):
    """What a neighbour's row gives a point to start from: its saved solution.json (a warm
    re-solve, :func:`rabbit_pin.solve` with ``initial=`` that Solution) or, if that file is
    missing, its coefficients."""
    path = out / point_dir(row) / "solution.json"
    return str(path) if path.is_file() else row["coefficients"]
