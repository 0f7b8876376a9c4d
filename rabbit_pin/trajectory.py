"""Polynomial joint paths with fixed end points (the paper's eq. 5, in Bernstein form).

Each q_k(t) is a polynomial of degree n on [0, T], written with Bernstein polynomials of
s = t / T: q_k(t) = sum_i alpha_{k,i} b_{i,n}(s). The end coefficients are the boundary
configurations, alpha_{k,0} = q_k(0) and alpha_{k,n} = q_k(T), so they hold exactly by
construction; the decision vector is the interior coefficients alpha_{k,1..n-1} (5 (n - 1) of
them, joint-major). Bernstein coefficients are angles [rad] close to the path itself, which keeps
the optimizer well scaled; :meth:`Polynomial.monomial` gives the paper's alpha_{k,i} of t^i.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

from .errors import InvalidArgumentError


def bernstein_to_monomial(n: int) -> np.ndarray:
    """(n+1, n+1) matrix W with b_{i,n}(s) = sum_j W[i, j] s^j."""
    W = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for j in range(i, n + 1):
            W[i, j] = comb(n, i) * comb(n - i, j - i) * (-1.0) ** (j - i)
    return W


@dataclass(frozen=True)
class Basis:
    """Bernstein basis values and time derivatives at sample times.

    Attributes
    ----------
    t : (N,) array [s]
    b0, b1, b2 : (N, n+1) arrays
        b_{i,n}(t/T) and its first and second time derivatives.
    """

    t: np.ndarray
    b0: np.ndarray
    b1: np.ndarray
    b2: np.ndarray


def basis(degree: int, duration: float, t: np.ndarray) -> Basis:
    t = np.asarray(t, dtype=float)
    s = t / duration
    W = bernstein_to_monomial(degree)
    j = np.arange(degree + 1)
    pw = s[:, None] ** j
    d1 = np.where(j >= 1, j * s[:, None] ** np.maximum(j - 1, 0), 0.0) / duration
    d2 = np.where(j >= 2, j * (j - 1) * s[:, None] ** np.maximum(j - 2, 0), 0.0) / duration**2
    return Basis(t, pw @ W.T, d1 @ W.T, d2 @ W.T)


@dataclass(frozen=True)
class Polynomial:
    """q(t) for one step: degree n, duration T, Bernstein coefficients (5, n+1)."""

    coefficients: np.ndarray
    duration: float

    @property
    def degree(self) -> int:
        return self.coefficients.shape[1] - 1

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, dq, ddq at times t, each (N, 5)."""
        b = basis(self.degree, self.duration, t)
        c = self.coefficients.T
        return b.b0 @ c, b.b1 @ c, b.b2 @ c

    def monomial(self) -> np.ndarray:
        """The paper's alpha (5, n+1): q_k(t) = sum_i alpha[k, i] t^i, t in seconds."""
        W = bernstein_to_monomial(self.degree)
        return (self.coefficients @ W) / self.duration ** np.arange(self.degree + 1)


@dataclass(frozen=True)
class Parametrization:
    """The affine map decision vector z -> Bernstein coefficients with fixed ends."""

    degree: int
    duration: float
    q_start: np.ndarray
    q_end: np.ndarray

    def __post_init__(self) -> None:
        if self.degree < 2:
            raise InvalidArgumentError(
                f"degree={self.degree}; expected >= 2 (degree 1 leaves no free coefficient)"
            )

    @property
    def size(self) -> int:
        return 5 * (self.degree - 1)

    def coefficients(self, z: np.ndarray) -> np.ndarray:
        c = np.empty((5, self.degree + 1))
        c[:, 0], c[:, -1] = self.q_start, self.q_end
        c[:, 1:-1] = np.asarray(z, dtype=float).reshape(5, self.degree - 1)
        return c

    def decision(self, coefficients: np.ndarray) -> np.ndarray:
        return np.asarray(coefficients)[:, 1:-1].ravel().copy()

    def polynomial(self, z: np.ndarray) -> Polynomial:
        return Polynomial(self.coefficients(z), self.duration)

    def straight_line(self) -> np.ndarray:
        """z of the straight-line interpolation q_start -> q_end."""
        s = np.arange(1, self.degree) / self.degree
        return (self.q_start[:, None] + (self.q_end - self.q_start)[:, None] * s).ravel()

    def sample(self, z: np.ndarray, b: Basis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.coefficients(z).T
        return b.b0 @ c, b.b1 @ c, b.b2 @ c
