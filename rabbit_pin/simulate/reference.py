"""The reference a controller tracks: a solution's actuated coordinates, as outputs
y = q_a - desired, in time (q_a*(t)) or in the phase (h(theta))."""

from __future__ import annotations

import numpy as np

from ..trajectory import bernstein_to_monomial


class Reference:
    """Desired actuated coordinates of a solution, as outputs y = q_a - desired."""

    def __init__(self, sol) -> None:
        self.T = float(sol.problem.duration)
        self.phase = sol.phase
        self.coefficients = np.asarray(sol.coefficients, dtype=float)
        self.degree = self.coefficients.shape[1] - 1
        if self.phase is not None:
            self.c = self.phase.c
            self.theta_plus = self.phase.theta_plus
            self.span = self.phase.theta_minus - self.theta_plus
        # one sample at a time: q_a = s^j @ K with the monomial coefficients K = W^T c^T
        j = np.arange(self.degree + 1, dtype=float)
        self._j, self._j1, self._j2 = j, np.maximum(j - 1, 0), np.maximum(j - 2, 0)
        self._d1, self._d2 = j, j * (j - 1)
        self._K = bernstein_to_monomial(self.degree).T @ self.coefficients[1:].T

    def _eval(self, x: float, duration: float):
        """Desired q_a and its first two derivatives w.r.t. x (time or phase) at one x."""
        s = x / duration
        K = self._K
        return (
            (s**self._j) @ K,
            (self._d1 * s**self._j1) @ K / duration,
            (self._d2 * s**self._j2) @ K / duration**2,
        )

    @property
    def kind(self) -> str:
        return "virtual constraints h(theta)" if self.phase is not None else "time q_a*(t)"

    def outputs(self, t: float, q: np.ndarray, dq: np.ndarray):
        """y, dy, L (4, 5) and extra (4,) with  d2y/dt2 = L ddq + extra."""
        S = np.eye(5)[1:]
        if self.phase is None:
            tau = min(max(t, 0.0), self.T)
            qd, vd, ad = self._eval(tau, self.T)
            if t > self.T:  # hold the final posture
                vd, ad = 0.0 * vd, 0.0 * ad
            return q[1:] - qd, dq[1:] - vd, S, -ad
        theta, rate = float(self.c @ q), float(self.c @ dq)
        h, h1, h2 = self._eval(theta - self.theta_plus, self.span)
        return q[1:] - h, dq[1:] - h1 * rate, S - np.outer(h1, self.c), -h2 * rate**2
