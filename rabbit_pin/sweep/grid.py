"""The grid of a sweep: its axes, the points and their warm-start chains, their folders."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidArgumentError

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
    return [round(v, 12) for v in values]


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
        for k in self.axes:
            if k not in AXES:
                raise InvalidArgumentError(f"unknown sweep axis {k!r}; expected one of {AXES}")
        if not self.timeout > 0:
            raise InvalidArgumentError(f"timeout={self.timeout}; expected > 0 seconds")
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
            if not self.values(a):
                raise InvalidArgumentError(f"sweep axis {a!r} has no values")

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
