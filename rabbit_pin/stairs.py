"""Stair geometry in the stance frame and the swing leg's clearance.

The stance tread is x in [-w/2, w/2] at z = 0, tread j (j = -1, 0, 1) is x in [(j - 1/2) w,
(j + 1/2) w] at z = j h; the outer treads extend to infinity. The solid is the union of the boxes
below the treads, so the signed distance of a point to the stairs is the minimum over the boxes of
its signed distance to each (every box is convex, so each distance is C^1 outside the box). The
optimizer constrains each box separately; :meth:`Stairs.segment_clearance` computes the exact
distance of a segment (the swing tibia) for the reported metric.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InvalidArgumentError

TREADS = (-1, 0, 1)


@dataclass(frozen=True)
class Stairs:
    """A flight of identical stairs; ``rise < 0`` descends, ``rise == 0`` is level ground.

    Attributes
    ----------
    tread : float [m]
        Horizontal width w of a tread.
    rise : float [m]
        Height h of a step.
    """

    tread: float = 0.40
    rise: float = 0.20

    def __post_init__(self) -> None:
        for name in ("tread", "rise"):
            if not np.isfinite(getattr(self, name)):
                raise InvalidArgumentError(f"stairs {name}={getattr(self, name)!r} is not finite")
        if self.tread <= 0.0:
            raise InvalidArgumentError(f"stairs tread={self.tread}; expected a positive width in m")

    @property
    def start_foot(self) -> np.ndarray:
        """Where the swing foot lifts off, (-w, -h)."""
        return np.array([-self.tread, -self.rise])

    @property
    def end_foot(self) -> np.ndarray:
        """Where the swing foot lands, (+w, +h)."""
        return np.array([self.tread, self.rise])

    def boxes(self) -> np.ndarray:
        """(3, 3) array of (x_min, x_max, z_top) for treads -1, 0, 1 (outer ones unbounded)."""
        w, h = self.tread, self.rise
        out = []
        for j in TREADS:
            lo = -np.inf if j == TREADS[0] else (j - 0.5) * w
            hi = np.inf if j == TREADS[-1] else (j + 0.5) * w
            out.append((lo, hi, j * h))
        return np.array(out)

    def profile(self, margin: float = 0.3) -> np.ndarray:
        """Polyline (M, 2) of the stair surface from behind tread -1 to beyond tread 1."""
        w, h = self.tread, self.rise
        pts = [(-1.5 * w - margin, -h)]
        for j in TREADS:
            lo, hi = (j - 0.5) * w, (j + 0.5) * w
            pts += [(lo, j * h), (hi, j * h)]
        pts[1] = (-1.5 * w, -h)
        pts.append((1.5 * w + margin, h))
        return np.array(pts)

    def box_distances(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance of points to each tread box, and its gradient.

        Parameters
        ----------
        p : (..., 2) array [m]

        Returns
        -------
        d : (..., 3) array [m], positive outside
        grad : (..., 3, 2) array, d d / d p
        """
        b = self.boxes()
        x, z = p[..., 0, None], p[..., 1, None]
        lo, hi, top = b[:, 0], b[:, 1], b[:, 2]
        left, right = lo - x, x - hi  # > 0 when outside on that side
        dx = np.maximum(left, right)
        sx = np.where(left >= right, -1.0, 1.0)  # d dx / d x
        dz = z - top
        ox, oz = np.maximum(dx, 0.0), np.maximum(dz, 0.0)
        norm = np.hypot(ox, oz)
        outside = norm > 0.0
        safe = np.where(outside, norm, 1.0)
        inside_x = dx >= dz
        d = np.where(outside, norm, np.maximum(dx, dz))
        gx = np.where(outside, ox / safe * sx, np.where(inside_x, sx, 0.0))
        gz = np.where(outside, oz / safe, np.where(inside_x, 0.0, 1.0))
        return d, np.stack((gx, gz), axis=-1)

    def nosings(self) -> tuple[np.ndarray, np.ndarray]:
        """Exposed (convex) stair edges and the direction into the solid at each.

        Returns
        -------
        corners : (C, 2) array [m]
        inward : (C, 2) array, unit bisector pointing into the solid
        A climb has the nosings of the stance tread and of the tread ahead, a descent those of
        the tread behind and of the stance tread, level ground none.
        """
        b = self.boxes()
        corners, inward = [], []
        for j in range(len(b)):
            lo, hi, top = b[j]
            if j > 0 and b[j - 1, 2] < top:
                corners.append((lo, top))
                inward.append((1.0, -1.0))
            if j < len(b) - 1 and b[j + 1, 2] < top:
                corners.append((hi, top))
                inward.append((-1.0, -1.0))
        return np.array(corners).reshape(-1, 2), np.array(inward).reshape(-1, 2) / np.sqrt(2.0)

    def nosing_distances(
        self, a: np.ndarray, b: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distance of each nosing to the segments [a, b] and its gradients.

        Unsigned, so continuous and C^1 away from 0: a sign for segments cutting through the edge
        would jump where the closest point reaches an end of the segment, which stalls the
        optimizer. A cut needs d = 0 on the way, which the constraint d >= margin forbids; the
        reported metric (:meth:`segment_clearance`) is exact and does see cuts.

        Parameters
        ----------
        a, b : (N, 2) arrays [m]

        Returns
        -------
        d : (N, C) array [m]
        dd_da, dd_db : (N, C, 2) arrays
        """
        corners, _ = self.nosings()
        ab = (b - a)[:, None, :]
        ca = corners[None, :, :] - a[:, None, :]
        L2 = np.maximum(np.einsum("nci,nci->nc", ab, ab), 1e-300)
        s = np.clip(np.einsum("nci,nci->nc", ca, ab) / L2, 0.0, 1.0)
        p = a[:, None, :] + s[..., None] * ab
        diff = p - corners[None]
        d = np.maximum(np.linalg.norm(diff, axis=-1), 1e-12)
        n = diff / d[..., None]
        return d, (1.0 - s)[..., None] * n, s[..., None] * n

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Signed distance of points (..., 2) to the stairs (positive above/outside)."""
        return self.box_distances(p)[0].min(axis=-1)

    def segment_clearance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Exact signed distance of segments [a, b] to the stairs, (...,) for (..., 2) ends.

        The signed distance to a convex box is convex, so along a segment its minimum is at an
        end, at the foot of the perpendicular from a box corner, or (inside) on a crossing of a
        box face; all those candidates are checked.
        """
        a, b = np.asarray(a, float), np.asarray(b, float)
        cands = [a, b]
        ab = b - a
        L2 = np.maximum(np.einsum("...i,...i->...", ab, ab), 1e-300)
        box = self.boxes()
        for lo, hi, top in box:
            for cx in (lo, hi):
                if np.isfinite(cx):
                    c = np.array([cx, top])
                    s = np.clip(np.einsum("...i,...i->...", c - a, ab) / L2, 0.0, 1.0)
                    cands.append(a + s[..., None] * ab)
                    # crossings of the vertical face x = cx and of the top z = top
                    with np.errstate(divide="ignore", invalid="ignore"):
                        sx = np.clip((cx - a[..., 0]) / ab[..., 0], 0.0, 1.0)
                    cands.append(a + np.nan_to_num(sx)[..., None] * ab)
            with np.errstate(divide="ignore", invalid="ignore"):
                sz = np.clip((top - a[..., 1]) / ab[..., 1], 0.0, 1.0)
            cands.append(a + np.nan_to_num(sz)[..., None] * ab)
        # a dense backstop: the minimum over 65 points along the segment
        s = np.linspace(0.0, 1.0, 65)
        pts = a[..., None, :] + s[:, None] * ab[..., None, :]
        dense = self.distance(pts).min(axis=-1)
        exact = np.min([self.distance(c) for c in cands], axis=0)
        return np.minimum(exact, dense)
