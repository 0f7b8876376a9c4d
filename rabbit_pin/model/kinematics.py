"""Closed-form planar kinematics of a tree of revolute joints about +-y.

Every joint of a planar biped rotates about an axis parallel to y, so the x-z projection of any
body-fixed point is a sum of constant vectors, each rotated by a linear combination of the joint
angles angles:

    p(angles) = sum_k R(c_k . angles) r_k,   R(a) (x, z) = (x cos a + z sin a, -x sin a + z cos a)

(R(a) is a rotation by a about +y, projected on x-z). Its derivative is d/da R(a) r = P R(a) r with
P (x, z) = (z, -x), i.e. y x r, and P P = -1, so position, Jacobian, J*dq, dJ/dt*dq and their
derivatives follow without any further kinematic tree traversal. :class:`PlanarPoints` holds the
terms (r_k, c_k) read once from a Pinocchio model at its neutral configuration, and evaluates
them for many samples at once with numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: P such that P @ (x, z) = (z, -x): the derivative of a rotation about +y.
P_ROT = np.array([[0.0, 1.0], [-1.0, 0.0]])


def rotate(angle: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Rotate x-z vectors about +y.

    Parameters
    ----------
    angle : (...,) array [rad]
    r : (..., 2) array, broadcastable against ``angle[..., None]``

    Returns
    -------
    (..., 2) array
    """
    c, s = np.cos(angle), np.sin(angle)
    x, z = r[..., 0], r[..., 1]
    return np.stack((x * c + z * s, -x * s + z * c), axis=-1)


def perp(r: np.ndarray) -> np.ndarray:
    """``P @ r`` for (..., 2) arrays: (x, z) -> (z, -x)."""
    return np.stack((r[..., 1], -r[..., 0]), axis=-1)


@dataclass(frozen=True)
class PlanarPoints:
    """Named body-fixed points of a planar tree, relative to the floating-base origin.

    Attributes
    ----------
    names : tuple of str
        Point names, P of them.
    r0 : (K, 2) array [m]
        The x-z vector of each term at angles = 0.
    angle_rows : (K, n) array
        Term k is rotated by ``angle_rows[k] @ angles`` (entries 0 or +-1: the axis signs of the
        joints above it).
    incidence : (P, K) array of 0/1
        Point p is the sum of the terms k with ``incidence[p, k] == 1``.
    """

    names: tuple[str, ...]
    r0: np.ndarray
    angle_rows: np.ndarray
    incidence: np.ndarray

    def index(self, name: str) -> int:
        return self.names.index(name)

    def terms(self, angles: np.ndarray) -> np.ndarray:
        """Rotated term vectors, (N, K, 2) for angles (N, n)."""
        return rotate(angles @ self.angle_rows.T, self.r0)

    def positions(self, angles: np.ndarray) -> np.ndarray:
        """Point positions relative to the base origin, (N, P, 2)."""
        return np.einsum("pk,nki->npi", self.incidence, self.terms(angles))

    def jacobians(self, angles: np.ndarray, terms: np.ndarray | None = None) -> np.ndarray:
        """d position / d angles, (N, P, 2, n)."""
        r = self.terms(angles) if terms is None else terms
        return np.einsum("pk,nki,kj->npij", self.incidence, perp(r), self.angle_rows)

    def bias_accelerations(
        self, angles: np.ndarray, dangles: np.ndarray, terms: np.ndarray | None = None
    ) -> np.ndarray:
        """dJ/dt @ dangles = -sum_k r_k (c_k . dangles)^2, (N, P, 2)."""
        r = self.terms(angles) if terms is None else terms
        w = dangles @ self.angle_rows.T
        return -np.einsum("pk,nki,nk->npi", self.incidence, r, w**2)


class FixedPoints:
    """Positions and Jacobians w.r.t. the paper's q of points fixed to the robot, for many
    samples at once, in complex form x + i z (one matrix product per batch).

    Each point is a weighted sum of the terms of :class:`PlanarPoints` (weights W (P, K): e.g.
    a point's incidence row minus the stance foot's, or a blend of two of them along a
    segment). With the angles = A q + angles0 of one stance leg, term k turns by
    alpha_k = a_k . q + b_k (a = angle_rows A, b = angle_rows angles0), and a rotation about +y
    is R(alpha) r = r e^{-i alpha} for r = x + i z (its derivative P R r, P (x, z) = (z, -x), is
    -i R r), so

        p = sum_k W_pk r_k e^{-i alpha_k},   d p / d q_j = -i sum_k W_pk r_k e^{-i alpha_k} a_kj:

    the rotations e^{-i alpha} (N, K), then one complex (N, K) @ (K, P (1 + 5)) product.

    Parameters
    ----------
    points : PlanarPoints
    A : (n, 5) array, angles0 : (n,) array
        The stance map, angles = A q + angles0.
    weights : (P, K) array
        Each point's weights over the terms.
    """

    def __init__(
        self, points: PlanarPoints, A: np.ndarray, angles0: np.ndarray, weights: np.ndarray
    ) -> None:
        keep = np.any(weights != 0.0, axis=0)
        rows = points.angle_rows[keep]
        self.a = np.ascontiguousarray((rows @ A).T)  # (5, K): alpha = q @ a + b
        self.b = rows @ angles0  # (K,)
        wr = weights[:, keep] * (points.r0[keep, 0] + 1j * points.r0[keep, 1])  # (P, K)
        jac = -1j * wr[:, :, None] * self.a.T[None]  # (P, K, 5)
        self.size = len(weights)
        jac = jac.transpose(1, 0, 2).reshape(len(rows), 5 * self.size)
        self.matrix = np.concatenate((wr.T, jac), axis=1)  # (K, P (1 + 5))

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (N, P) and Jacobians d p / d q (N, P, 5), complex x + i z [m, m/rad], at
        configurations q (N, 5)."""
        out = np.exp(-1j * (q @ self.a + self.b)) @ self.matrix
        return out[:, : self.size], out[:, self.size :].reshape(len(q), self.size, 5)
