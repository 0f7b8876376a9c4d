"""Stair geometry in the stance frame: the flight, exact signed distances, the optimizer's boxes.

Tread j is x in [(j - 1/2) w, (j + 1/2) w] at z = j h (the stance tread j = 0 at z = 0); the
flight goes on in both directions. The solid is the union of the boxes B_j below the treads and
the air the union of the columns A_j above them, so the exact signed distance of a point is
min_j dist(p, B_j) outside and -min_j dist(p, A_j) inside (:meth:`Stairs.distance`), over the
treads within reach of the point (:meth:`Stairs.flight`); :meth:`Stairs.segment_clearance` is
the exact minimum of it along a segment (a body segment), penetration included.

The optimizer's swing-tibia rows use :meth:`Stairs.box_distances` over the treads -1, 0, 1 (the
outer ones unbounded; each box distance is C^1 outside the box) and the nosings; the body rows
(:mod:`rabbit_pin.limits`) use the same boxes over the flight the robot can reach.
"""

from __future__ import annotations

import functools
import numbers
from dataclasses import dataclass

import numpy as np

from .box_union import min_at, point_sd, switch_points
from .errors import InvalidArgumentError

TREADS = (-1, 0, 1)
#: The narrowest tread [m] (the exact distances look at every tread within reach).
MIN_TREAD = 1e-3


@dataclass(frozen=True)
class Stairs:
    """A flight of identical stairs; ``rise < 0`` descends, ``rise == 0`` is level ground.

    Attributes
    ----------
    tread : float [m]
        Horizontal width w of a tread.
    rise : float [m]
        Height h of a step.
    foot_offset : float [m]
        Where the stance foot stands on its tread: its x from the tread's middle (positive:
        toward the tread ahead). In the stance frame tread j then spans x in [(j - 1/2) w -
        foot_offset, (j + 1/2) w - foot_offset]; the other foot stands at the same offset on
        its tread, so a step still goes from (-w, -h) to (w, h) (``start_foot``, ``end_foot``).
    """

    tread: float = 0.40
    rise: float = 0.20
    foot_offset: float = 0.0

    def __post_init__(self) -> None:
        for name in ("tread", "rise", "foot_offset"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise InvalidArgumentError(f"stairs {name}={v!r}; expected a finite number in m")
            if not np.isfinite(v):
                raise InvalidArgumentError(f"stairs {name}={v!r} is not finite")
        if self.tread <= 0.0:
            raise InvalidArgumentError(f"stairs tread={self.tread}; expected a positive width in m")
        if abs(self.foot_offset) >= 0.5 * self.tread:
            raise InvalidArgumentError(
                f"stairs foot_offset={self.foot_offset} m; expected the foot on its tread, "
                f"|offset| < tread / 2 = {0.5 * self.tread:g}"
            )
        if self.tread < MIN_TREAD:
            raise InvalidArgumentError(
                f"stairs tread={self.tread:g} m; expected at least {MIN_TREAD:g} m (a robot's "
                "reach would span millions of treads)"
            )

    @property
    def start_foot(self) -> np.ndarray:
        """Where the swing foot lifts off, (-w, -h)."""
        return np.array([-self.tread, -self.rise])

    @property
    def end_foot(self) -> np.ndarray:
        """Where the swing foot lands, (+w, +h)."""
        return np.array([self.tread, self.rise])

    def boxes(
        self, first: int = TREADS[0], last: int = TREADS[-1], unbounded: bool = True
    ) -> np.ndarray:
        """(K, 3) array of (x_min, x_max, z_top) for treads ``first .. last``.

        The defaults are the optimizer's three treads -1, 0, 1, the outer ones unbounded
        (``unbounded``); :meth:`flight` gives the treads a set of points can reach, and the
        exact distances (:meth:`distance`, :meth:`segment_clearance`) use those, bounded.
        """
        w, h, off = self.tread, self.rise, self.foot_offset
        j = np.arange(first, last + 1, dtype=float)
        lo, hi = (j - 0.5) * w - off, (j + 0.5) * w - off
        if unbounded:
            lo[0], hi[-1] = -np.inf, np.inf
        return np.stack((lo, hi, j * h), axis=-1)

    def reach(self, p: np.ndarray) -> np.ndarray:
        """How far from each point (..., 2) the stair surface can be at most [m] (...,).

        The surface lies in the band of vertical height |h| around the line z = h x / w, which
        every line perpendicular to it crosses; so the distance from p to the surface is at
        most p's distance to the band's far side, measured along that perpendicular.
        """
        p = np.asarray(p, float)
        w, h = self.tread, self.rise
        x = p[..., 0] + self.foot_offset  # from the stance tread's middle
        return (np.abs(p[..., 1] - h * x / w) + abs(h)) * w / np.hypot(h, w)

    def flight(self, p: np.ndarray) -> tuple[int, int]:
        """The treads (first, last) within reach of points p (..., 2): no tread outside them
        is nearer to any of the points (or to any point between two of them) than the stair
        surface is."""
        p = np.asarray(p, float).reshape(-1, 2)
        r = self.reach(p)
        w, x = self.tread, p[:, 0] + self.foot_offset
        first = int(np.floor(np.min(x - r) / w + 0.5)) - 1
        last = int(np.ceil(np.max(x + r) / w - 0.5)) + 1
        return first, last

    def profile(
        self, margin: float = 0.3, first: int = TREADS[0], last: int = TREADS[-1]
    ) -> np.ndarray:
        """Polyline (M, 2) of the stair surface from behind tread ``first`` to beyond tread
        ``last`` (default -1 .. 1; :meth:`flight` gives the treads a motion reaches)."""
        w, h = self.tread, self.rise
        pts = [((first - 0.5) * w - margin, first * h)]
        for j in range(first, last + 1):
            lo, hi = (j - 0.5) * w, (j + 0.5) * w
            pts += [(lo, j * h), (hi, j * h)]
        pts[1] = ((first - 0.5) * w, first * h)
        pts.append(((last + 0.5) * w + margin, last * h))
        return np.array(pts) - np.array([self.foot_offset, 0.0])

    def box_distances(
        self, p: np.ndarray, box: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance of points to each tread box, and its gradient.

        Parameters
        ----------
        p : (..., 2) array [m]
        box : (K, 3) array, optional
            The boxes (:meth:`boxes`); default the three treads -1, 0, 1.

        Returns
        -------
        d : (..., K) array [m], positive outside
        grad : (..., K, 2) array, d d / d p
        """
        d, gx, gz = self.box_distances_xz(p[..., 0], p[..., 1], box)
        grad = np.empty((*d.shape, 2))
        grad[..., 0], grad[..., 1] = gx, gz
        return d, grad

    def box_distances_xz(
        self, x: np.ndarray, z: np.ndarray, box: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`box_distances` of the points (x, z) (..., each), with the gradient's
        components apart: (d, d d / d x, d d / d z), each (..., K)."""
        b = self._treads if box is None else box
        x, z = x[..., None], z[..., None]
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
        return d, gx, gz

    @functools.cached_property
    def _treads(self) -> np.ndarray:
        """:meth:`boxes` of the optimizer's three treads, built once (read-only)."""
        return _read_only(self.boxes())

    @functools.cached_property
    def nosing_points(self) -> np.ndarray:
        """The nosings of the three treads -1, 0, 1 (:meth:`nosings`) as complex x + i z [m],
        (C,), built once (read-only)."""
        c = self.nosings()[0]
        return _read_only(c[:, 0] + 1j * c[:, 1])

    def nosings(self, box: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Exposed (convex) stair edges and the direction into the solid at each.

        Returns
        -------
        corners : (C, 2) array [m]
        inward : (C, 2) array, unit bisector pointing into the solid
        A climb has the nosings of the stance tread and of the tread ahead, a descent those of
        the tread behind and of the stance tread, level ground none.
        """
        b = self.boxes() if box is None else box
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
        self, a: np.ndarray, b: np.ndarray, corners: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Distance of each nosing to the segments [a, b] and its gradients.

        Unsigned, so continuous and C^1 away from 0: a sign for segments cutting through the edge
        would jump where the closest point reaches an end of the segment, which stalls the
        optimizer. A cut needs d = 0 on the way, which the constraint d >= margin forbids; the
        reported metric (:meth:`segment_clearance`) is exact and does see cuts.

        Parameters
        ----------
        a, b : (N, 2) arrays [m]
        corners : (C, 2) array [m], optional
            The nosings; default those of the three treads -1, 0, 1 (:meth:`nosings`).

        Returns
        -------
        d : (N, C) array [m]
        dd_da, dd_db : (N, C, 2) arrays
        """
        c = self.nosing_points if corners is None else corners[:, 0] + 1j * corners[:, 1]
        d, n, s = self.nosing_distances_complex(a[:, 0] + 1j * a[:, 1], b[:, 0] + 1j * b[:, 1], c)
        n2 = np.empty((*n.shape, 2))
        n2[..., 0], n2[..., 1] = n.real, n.imag
        return d, (1.0 - s)[..., None] * n2, s[..., None] * n2

    def nosing_distances_complex(
        self, a: np.ndarray, b: np.ndarray, corners: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`nosing_distances` with points as complex numbers x + i z.

        Parameters
        ----------
        a, b : (N,) complex arrays [m]
            The segments' ends.
        corners : (C,) complex array [m], optional
            Default the nosings of the three treads -1, 0, 1.

        Returns
        -------
        d : (N, C) array [m]
        n : (N, C) complex array
            The unit vector from the nosing to the nearest point of the segment.
        s : (N, C) array
            Where that point is along the segment (0 at a, 1 at b): d d / d a = (1 - s) n,
            d d / d b = s n.
        """
        c = self.nosing_points if corners is None else corners
        ab = (b - a)[:, None]
        ca = c[None, :] - a[:, None]
        L2 = np.maximum(ab.real * ab.real + ab.imag * ab.imag, 1e-300)
        s = np.minimum(np.maximum((ca.real * ab.real + ca.imag * ab.imag) / L2, 0.0), 1.0)
        diff = s * ab - ca  # the nearest point minus the nosing
        d = np.maximum(np.abs(diff), 1e-12)
        return d, diff / d, s

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Exact signed distance of points (..., 2) to the whole flight of stairs [m], (...,):
        positive outside (above), negative inside the solid (minus the depth)."""
        p = np.asarray(p, float)
        flat = p.reshape(-1, 2)
        if not len(flat):
            return np.zeros(p.shape[:-1])
        return point_sd(flat, self.boxes(*self.flight(flat), unbounded=False)).reshape(p.shape[:-1])

    def segment_clearance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Exact signed distance of segments [a, b] to the whole flight, (...,) for (..., 2)
        ends: the minimum over the segment of :meth:`distance`, negative when it cuts into the
        stairs (minus the depth of its deepest point).

        The solid is the union of the tread boxes B_j and the air the union of the columns A_j
        above the treads; outside, the distance is min_j dist(p, B_j), inside it is
        -min_j dist(p, A_j). Each of these is convex along the segment, so the minimum over the
        segment lies at an end, at the foot of the perpendicular from a box corner, on a
        crossing of a face line, or (inside) where the distances to two air columns are equal
        (the deepest point between two faces, e.g. the middle of a box); all of these are
        candidates, and the exact signed distance is taken at each.
        """
        a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
        shape = a.shape[:-1]
        a, b = a.reshape(-1, 2), b.reshape(-1, 2)
        if not len(a):
            return np.zeros(shape)
        out = np.empty(len(a))
        for i in range(0, len(a), _CHUNK):
            out[i : i + _CHUNK] = self._segment_chunk(a[i : i + _CHUNK], b[i : i + _CHUNK])
        return out.reshape(shape)

    def least_segment_clearance(self, a: np.ndarray, b: np.ndarray) -> float:
        """The least :meth:`segment_clearance` of segments [a, b] (N, 2) (inf for none), exact,
        with the exact computation only where the least can be.

        The signed distance is 1-Lipschitz, so over a segment it is at least its value at the
        nearest of :data:`LEAST_PIECES` + 1 evenly spaced points minus half their spacing, and at
        most the least of those values: the segments whose lower bound exceeds the least upper
        bound of all cannot hold the least."""
        a, b = np.asarray(a, float).reshape(-1, 2), np.asarray(b, float).reshape(-1, 2)
        if not len(a):
            return float("inf")
        f = np.linspace(0.0, 1.0, LEAST_PIECES + 1)
        d = self.distance(a[:, None] + f[None, :, None] * (b - a)[:, None])  # (N, P + 1)
        half = 0.5 * np.hypot(*(b - a).T) / LEAST_PIECES
        lower = d.min(axis=1) - half - 1e-12
        near = lower <= d.min()
        return float(self.segment_clearance(a[near], b[near]).min())

    def _segment_chunk(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        w = self.tread
        ends = np.concatenate((a, b))
        first, last = self.flight(ends)
        box = self.boxes(first, last, unbounded=False)  # (K, 3)
        lo, hi, top = box[:, 0], box[:, 1], box[:, 2]
        # each segment's own treads (those within its reach), as a mask over the flight
        r = np.maximum(self.reach(a), self.reach(b))
        ax, bx = a[:, 0] + self.foot_offset, b[:, 0] + self.foot_offset  # from tread 0's middle
        xmin, xmax = np.minimum(ax, bx) - r, np.maximum(ax, bx) + r
        j = np.arange(first, last + 1)
        own = (j[None] >= np.floor(xmin / w + 0.5)[:, None] - 1) & (
            j[None] <= np.ceil(xmax / w - 0.5)[:, None] + 1
        )  # (N, K)
        u = b - a
        L2 = np.maximum(np.einsum("ni,ni->n", u, u), 1e-300)
        cands = [np.zeros((len(a), 1)), np.ones((len(a), 1))]
        # perpendicular feet from the top corners of every box
        for cx in (lo, hi):
            c = np.stack((np.broadcast_to(cx, top.shape), top), axis=-1)  # (K, 2)
            feet = np.einsum("nki,ni->nk", c[None] - a[:, None], u) / L2[:, None]
            cands.append(np.where(own, feet, np.nan))
        # crossings of the face lines x = lo, x = hi, z = top
        with np.errstate(divide="ignore", invalid="ignore"):
            for line, axis in ((lo, 0), (hi, 0), (top, 1)):
                cross = (line[None] - a[:, axis, None]) / u[:, axis, None]
                cands.append(np.where(own, cross, np.nan))
        out = np.full(len(a), np.inf)
        min_at(out, np.concatenate(cands, axis=1), a, u, box)
        # the inside candidates only for the segments that reach the solid: one that stays
        # outside has its minimum among the others (a crossing into the solid is a candidate
        # at distance 0, within rounding)
        inside = np.flatnonzero(out <= _INSIDE_TOL)
        if len(inside):
            part = out[inside]
            switch = switch_points(a[inside], u[inside], box, own[inside])
            min_at(part, switch, a[inside], u[inside], box)
            out[inside] = part
        return out


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


#: Pieces of each segment whose points bound :meth:`Stairs.least_segment_clearance`.
LEAST_PIECES = 8
#: Segments handled at once by :meth:`Stairs.segment_clearance` (bounds its memory).
_CHUNK = 64
#: Segments whose other candidates come this close to the stairs [m] get the inside candidates
#: too (a crossing into the solid is a candidate at distance 0 up to rounding).
_INSIDE_TOL = 1e-9
