"""Exact signed distances to a union of boxes that tile their strips (a flight of stairs):
of points, and the candidates where a segment's least lies (:meth:`rabbit_pin.stairs.Stairs.
segment_clearance` gathers them). The solid is the union of the boxes, the air the union of
the columns above them; outside, the distance is the least to a box, inside minus the least to
an air column."""

from __future__ import annotations

import numpy as np

#: Point-box pairs evaluated at once (bounds the memory of the candidates' distances).
POINTS = 4_000_000
#: Air columns up to this many treads apart are paired for the inside candidates.
PAIR_SPAN = 2


def min_at(out: np.ndarray, s: np.ndarray, a: np.ndarray, u: np.ndarray, box) -> None:
    """out[n] = min(out[n], signed distance at a[n] + s[n, c] u[n]) over the finite candidates
    s (N, C), clipped to the segment."""
    seg, col = np.nonzero(np.isfinite(s))
    s = np.clip(s[seg, col], 0.0, 1.0)
    pts = a[seg] + s[:, None] * u[seg]
    step = max(1, POINTS // len(box))
    for i in range(0, len(pts), step):
        np.minimum.at(out, seg[i : i + step], point_sd(pts[i : i + step], box))


def point_sd(p: np.ndarray, box: np.ndarray) -> np.ndarray:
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


def switch_points(a: np.ndarray, u: np.ndarray, box: np.ndarray, own: np.ndarray) -> np.ndarray:
    """Parameters s in [0, 1] (N, M) along the segments a + s u where the distances to two air
    columns (treads up to ``PAIR_SPAN`` apart, both among the segment's ``own``) are equal;
    NaN where there is none. Each distance squared is a quadratic in s between the points
    where a face line is crossed, so every piece gives at most two roots."""
    K = len(box)
    pairs = [(i, k) for i in range(K) for k in range(i + 1, min(K, i + PAIR_SPAN + 1))]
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
