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

import numbers
from dataclasses import dataclass

import numpy as np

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
    """

    tread: float = 0.40
    rise: float = 0.20

    def __post_init__(self) -> None:
        for name in ("tread", "rise"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise InvalidArgumentError(f"stairs {name}={v!r}; expected a finite number in m")
            if not np.isfinite(v):
                raise InvalidArgumentError(f"stairs {name}={v!r} is not finite")
        if self.tread <= 0.0:
            raise InvalidArgumentError(f"stairs tread={self.tread}; expected a positive width in m")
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
        w, h = self.tread, self.rise
        j = np.arange(first, last + 1, dtype=float)
        lo, hi = (j - 0.5) * w, (j + 0.5) * w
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
        return (np.abs(p[..., 1] - h * p[..., 0] / w) + abs(h)) * w / np.hypot(h, w)

    def flight(self, p: np.ndarray) -> tuple[int, int]:
        """The treads (first, last) within reach of points p (..., 2): no tread outside them
        is nearer to any of the points (or to any point between two of them) than the stair
        surface is."""
        p = np.asarray(p, float).reshape(-1, 2)
        r = self.reach(p)
        w = self.tread
        first = int(np.floor(np.min(p[:, 0] - r) / w + 0.5)) - 1
        last = int(np.ceil(np.max(p[:, 0] + r) / w - 0.5)) + 1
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
        return np.array(pts)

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
        b = self.boxes() if box is None else box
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
        if corners is None:
            corners = self.nosings()[0]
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
        """Exact signed distance of points (..., 2) to the whole flight of stairs [m], (...,):
        positive outside (above), negative inside the solid (minus the depth)."""
        p = np.asarray(p, float)
        flat = p.reshape(-1, 2)
        if not len(flat):
            return np.zeros(p.shape[:-1])
        return _point_sd(flat, self.boxes(*self.flight(flat), unbounded=False)).reshape(
            p.shape[:-1]
        )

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
        xmin, xmax = np.minimum(a[:, 0], b[:, 0]) - r, np.maximum(a[:, 0], b[:, 0]) + r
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
        _min_at(out, np.concatenate(cands, axis=1), a, u, box)
        # the inside candidates only for the segments that reach the solid: one that stays
        # outside has its minimum among the others (a crossing into the solid is a candidate
        # at distance 0, within rounding)
        inside = np.flatnonzero(out <= _INSIDE_TOL)
        if len(inside):
            part = out[inside]
            switch = _switch_points(a[inside], u[inside], box, own[inside])
            _min_at(part, switch, a[inside], u[inside], box)
            out[inside] = part
        return out


def _min_at(out: np.ndarray, s: np.ndarray, a: np.ndarray, u: np.ndarray, box) -> None:
    """out[n] = min(out[n], signed distance at a[n] + s[n, c] u[n]) over the finite candidates
    s (N, C), clipped to the segment."""
    seg, col = np.nonzero(np.isfinite(s))
    s = np.clip(s[seg, col], 0.0, 1.0)
    pts = a[seg] + s[:, None] * u[seg]
    step = max(1, _POINTS // len(box))
    for i in range(0, len(pts), step):
        np.minimum.at(out, seg[i : i + step], _point_sd(pts[i : i + step], box))


#: Pieces of each segment whose points bound :meth:`Stairs.least_segment_clearance`.
LEAST_PIECES = 8
#: Segments handled at once by :meth:`Stairs.segment_clearance` (bounds its memory).
_CHUNK = 64
#: Point-box pairs evaluated at once (bounds the memory of the candidates' distances).
_POINTS = 4_000_000
#: Segments whose other candidates come this close to the stairs [m] get the inside candidates
#: too (a crossing into the solid is a candidate at distance 0 up to rounding).
_INSIDE_TOL = 1e-9
#: Air columns up to this many treads apart are paired for the inside candidates.
_PAIR_SPAN = 2


def _point_sd(p: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Exact signed distance of points (M, 2) to the union of bounded boxes (K, 3) that tile
    their strips: min over boxes outside, minus the distance to the nearest air column
    inside."""
    x, z = p[:, 0, None], p[:, 1, None]
    lo, hi, top = box[:, 0], box[:, 1], box[:, 2]
    dx = np.maximum(lo - x, x - hi)
    dz = z - top
    ox, oz = np.maximum(dx, 0.0), np.maximum(dz, 0.0)
    # a box's signed distance: the length of the outside part, or (inside) the nearest face's
    # (sqrt of the squares, not np.hypot: 5x faster here, and these are metres)
    sd_box = (np.sqrt(ox * ox + oz * oz) + np.minimum(np.maximum(dx, dz), 0.0)).min(axis=1)
    below = np.maximum(-dz, 0.0)
    depth = np.sqrt(ox * ox + below * below).min(axis=1)
    return np.where(sd_box < 0.0, -depth, sd_box)


def _switch_points(a: np.ndarray, u: np.ndarray, box: np.ndarray, own: np.ndarray) -> np.ndarray:
    """Parameters s in [0, 1] (N, M) along the segments a + s u where the distances to two air
    columns (treads up to ``_PAIR_SPAN`` apart, both among the segment's ``own``) are equal;
    NaN where there is none. Each distance squared is a quadratic in s between the points
    where a face line is crossed, so every piece gives at most two roots."""
    K = len(box)
    pairs = [(i, k) for i in range(K) for k in range(i + 1, min(K, i + _PAIR_SPAN + 1))]
    if not pairs:
        return np.full((len(a), 0), np.nan)
    I, Kk = np.array(pairs).T
    lo, hi, top = box[:, 0], box[:, 1], box[:, 2]
    ax, az, ux, uz = (v[:, None] for v in (a[:, 0], a[:, 1], u[:, 0], u[:, 1]))
    with np.errstate(divide="ignore", invalid="ignore"):
        brk = [(lo[idx][None] - ax) / ux for idx in (I, Kk)]
        brk += [(hi[idx][None] - ax) / ux for idx in (I, Kk)]
        brk += [(top[idx][None] - az) / uz for idx in (I, Kk)]
    n, P = len(a), len(pairs)
    edges = np.concatenate(
        [np.zeros((n, P, 1)), np.ones((n, P, 1))]
        + [np.where(np.isfinite(e), np.clip(e, 0.0, 1.0), 0.0)[..., None] for e in brk],
        axis=2,
    )
    edges.sort(axis=2)
    s0, s1 = edges[..., :-1], edges[..., 1:]  # (n, P, 7) pieces
    mid = 0.5 * (s0 + s1)
    xm, zm = ax[..., None] + mid * ux[..., None], az[..., None] + mid * uz[..., None]

    def square(idx):
        """(A, B, C) of the column's distance squared, A s^2 + B s + C, on each piece."""
        l, h_, t = (v[idx][None, :, None] for v in (lo, hi, top))
        left, right = l - xm, xm - h_
        c0 = np.where(left > 0, l - ax[..., None], np.where(right > 0, ax[..., None] - h_, 0.0))
        c1 = np.where(left > 0, -ux[..., None], np.where(right > 0, ux[..., None], 0.0))
        below = t - zm > 0
        e0 = np.where(below, t - az[..., None], 0.0)
        e1 = np.where(below, -uz[..., None], 0.0)
        return c1**2 + e1**2, 2 * (c0 * c1 + e0 * e1), c0**2 + e0**2

    Ai, Bi, Ci = square(I)
    Ak, Bk, Ck = square(Kk)
    A, B, C = Ai - Ak, Bi - Bk, Ci - Ck
    scale = np.maximum(np.abs(A) + np.abs(B) + np.abs(C), 1e-300)
    quad = np.abs(A) > 1e-12 * scale
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(np.where(quad, B**2 - 4 * A * C, np.nan))
        r1 = np.where(quad, (-B - disc) / (2 * A), -C / B)
        r2 = np.where(quad, (-B + disc) / (2 * A), np.nan)
    roots = np.stack((r1, r2), axis=-1)  # (n, P, 7, 2)
    tol = 1e-12
    ok = (roots >= s0[..., None] - tol) & (roots <= s1[..., None] + tol)
    ok &= (own[:, I] & own[:, Kk])[:, :, None, None]
    return np.where(ok, roots, np.nan).reshape(n, -1)
