"""The atlas of a sweep: its table (atlas.csv), its map (atlas.png), the progress line."""

from __future__ import annotations

import csv
import io
import math
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from ..errors import InvalidArgumentError, SweepError
from ..outputs import replace_with
from ..solution import write_atomically
from .grid import AXES, SweepSpec
from .point import METRIC_COLUMNS, U_COLUMNS


def table_columns() -> list[str]:
    return [
        *AXES,
        "success",
        "status",
        "message",
        "cost",
        *METRIC_COLUMNS,
        *U_COLUMNS,
        "iterations",
        "start",
        "wall_time",
    ]


def write_table(rows: Iterable[dict], path: str | Path) -> Path:
    """Write atlas.csv atomically."""
    cols = table_columns()
    fh = io.StringIO(newline="")
    w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k) for k in cols})
    return write_atomically(Path(path), fh.getvalue())


def read_table(path: str | Path) -> list[dict]:
    """The rows of an atlas.csv (strings)."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            return list(csv.DictReader(fh))
    except FileNotFoundError:
        raise SweepError(f"{path}: no such file; expected a sweep's atlas.csv") from None
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise SweepError(f"{path}: not a readable atlas.csv ({exc})") from None


def plot_atlas(spec: SweepSpec, rows: list[dict], path: str | Path, axes=None) -> Path:
    """Cost over two axes (the least cost over the others); failed points marked x."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if axes is not None and (
        len(axes) != 2 or any(a not in AXES for a in axes) or axes[0] == axes[1]
    ):
        raise InvalidArgumentError(
            f"axes={axes!r}; expected two of {AXES}, not the same one twice, e.g. rise,duration"
        )
    varying = [a for a in AXES if len(spec.values(a)) > 1] or ["rise", "duration"]
    ax_x, ax_y = axes or (varying + [a for a in AXES if a not in varying])[:2]
    xs, ys = spec.values(ax_x), spec.values(ax_y)
    cost = np.full((len(ys), len(xs)), np.nan)
    ok = np.zeros_like(cost, dtype=bool)
    for r in rows:
        i, j = ys.index(r[ax_y]), xs.index(r[ax_x])
        if r["success"] and not (cost[i, j] <= r["cost"]):
            cost[i, j], ok[i, j] = r["cost"], True
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if ok.any():
        im = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(cost), shading="flat")
        fig.colorbar(im, ax=ax, label="cost J = ∫Σu² dt [N²·m²·s]")
    bad = [(xs[j], ys[i]) for i in range(len(ys)) for j in range(len(xs)) if not ok[i, j]]
    if bad:
        bx, by = zip(*bad, strict=True)
        ax.plot(bx, by, "kx", ms=9, label="no feasible optimum")
        ax.legend(loc="upper right")
    units = {
        "rise": "rise h [m]",
        "tread": "tread w [m]",
        "duration": "step duration T [s]",
        "mu": "friction available mu",
    }
    ax.set_xlabel(units[ax_x])
    ax.set_ylabel(units[ax_y])
    ax.set_title(f"{spec.robot}: feasible steps and their cost ({len(rows)} points)")
    fig.tight_layout()
    replace_with(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return Path(path)


def _edges(v: list[float]) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5]) if v[0] == 0 else v[0] * np.array([0.9, 1.1])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate(([2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]))


def text_progress(stream=sys.stderr) -> Callable[[int, int, int, float], None]:
    """A one-line progress bar: done/total, failed, ETA."""

    def show(done: int, failed: int, total: int, eta: float) -> None:
        width = 30
        fill = int(width * done / max(total, 1))
        eta_s = "--" if not math.isfinite(eta) else f"{int(eta // 60)}m{int(eta % 60):02d}s"
        stream.write(
            f"\r[{'#' * fill}{'.' * (width - fill)}] {done}/{total} done, {failed} failed, "
            f"ETA {eta_s} "
        )
        if done == total:
            stream.write("\n")
        stream.flush()

    return show
