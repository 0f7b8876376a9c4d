"""What the replay scene is, as plain data: the stair boxes and the camera placement."""

from __future__ import annotations

import math

import numpy as np

from ..errors import InvalidArgumentError

#: Depth of the stairs along y [m] and their thickness below the lowest tread [m].
STAIR_DEPTH = 0.5
STAIR_BASE = 0.15
#: Thickness of the darker plate that marks each tread [m].
TREAD_PLATE = 0.02
#: Vertical field of view of the camera [deg] (meshcat's default 75 deg distorts a lot).
CAMERA_FOV = 40.0
STAIR_COLORS = (0xD8CCB8, 0xC8BBA5)
TREAD_COLOR = 0x7A5C3E


def stair_boxes(
    rise: float, tread: float, first: int, last: int, foot_offset: float = 0.0
) -> list[tuple]:
    """(name, meshcat Box, colour, centre (3,)) of treads k = first..last.

    Tread k covers x in [(k - 1/2) w - d, (k + 1/2) w - d] with its top at z = k h (d the
    feet's ``foot_offset`` on their treads, :class:`~rabbit_pin.Stairs`), solid down to below
    the lowest tread (a block capped by a darker tread plate), so the risers are the boxes'
    faces at x = (k +- 1/2) w - d. The stairs span y in [-STAIR_DEPTH / 2, STAIR_DEPTH / 2].
    """
    if not (math.isfinite(tread) and tread > 0):
        raise InvalidArgumentError(f"tread={tread!r}; expected a finite tread > 0 m")
    if not math.isfinite(rise):
        raise InvalidArgumentError(f"rise={rise!r}; expected a finite rise [m]")
    if last < first:
        raise InvalidArgumentError(f"stairs first={first} > last={last}")
    import meshcat.geometry as mg

    bottom = min(first * rise, last * rise) - STAIR_BASE
    out = []
    for k in range(first, last + 1):
        for part, z0, z1, color in (
            ("block", bottom, k * rise - TREAD_PLATE, STAIR_COLORS[k % 2]),
            ("plate", k * rise - TREAD_PLATE, k * rise, TREAD_COLOR),
        ):
            centre = np.array([k * tread - foot_offset, 0.0, 0.5 * (z0 + z1)])
            box = mg.Box([tread, STAIR_DEPTH, z1 - z0])
            out.append((f"tread_{k - first:03d}/{part}", box, color, centre))
    return out


def camera_for_box(lo, hi, fov: float = CAMERA_FOV) -> tuple[np.ndarray, np.ndarray]:
    """(target, position) [m] of a camera that sees the x-z rectangle ``lo``..``hi`` (world
    (x, z) corners) from the side, a little ahead and above, filling a 16:9 page; ``fov`` is
    the vertical field of view [deg]."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if lo.shape != (2,) or hi.shape != (2,) or not np.all(np.isfinite(np.r_[lo, hi])):
        raise InvalidArgumentError("frame_box corners must be finite (x, z) pairs")
    if not (math.isfinite(fov) and 1.0 <= fov <= 170.0):
        raise InvalidArgumentError(f"fov={fov!r}; expected degrees in [1, 170]")
    centre, half = 0.5 * (lo + hi), 0.5 * np.abs(hi - lo)
    tan_v = math.tan(math.radians(fov / 2))
    dist = 1.15 * max(half[1] / tan_v, half[0] / (tan_v * 16 / 9)) + STAIR_DEPTH / 2
    direction = np.array([-0.3, -1.0, 0.35])
    direction /= np.linalg.norm(direction)
    target = np.array([centre[0], 0.0, centre[1]])
    return target, target + dist * direction
