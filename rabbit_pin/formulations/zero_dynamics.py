"""The exact zero dynamics' quadratures: Chebyshev interpolants on [0, 1] and the integrated
momentum (see :mod:`.phase`).

zeta = sigma^2 / 2 obeys d zeta / d theta = -g1 I along the zero dynamics, so with the phase
s = (theta - theta+) / span in [0, 1], zeta(s) = zeta0 - span int_0^s g1 I ds: a fixed linear
map (:func:`cheb_integral`) of the integrand's values at the Chebyshev nodes.
"""

from __future__ import annotations

import numpy as np

#: Degree of the Chebyshev interpolants of g1 I and 1/theta_dot over the step.
CHEBYSHEV_DEGREE = 48
#: zeta never enters a square root below this fraction of its lift-off value (keeps every
#: quantity finite when a trial point stalls; the momentum rows report the violation).
ZETA_FLOOR = 1e-9


def cheb_integral(points: np.ndarray, degree: int = CHEBYSHEV_DEGREE) -> np.ndarray:
    """W (len(points), degree + 1): int_0^s f ds ~= W @ f(nodes) for the Chebyshev interpolant
    of f on [0, 1] through :func:`cheb_nodes`."""
    C = np.polynomial.chebyshev
    order = degree + 1
    xk = C.chebpts1(order)
    values_to_coef = C.chebvander(xk, degree).T
    values_to_coef[0] /= order
    values_to_coef[1:] /= 0.5 * order
    xs = 2.0 * np.asarray(points, dtype=float) - 1.0
    integ = np.column_stack(
        [0.5 * C.chebval(xs, C.chebint(np.eye(order)[j], lbnd=-1.0)) for j in range(order)]
    )
    return integ @ values_to_coef


def cheb_nodes(degree: int = CHEBYSHEV_DEGREE) -> np.ndarray:
    return 0.5 * (np.polynomial.chebyshev.chebpts1(degree + 1) + 1.0)


def zeta_at(zeta0, f, W, span, dzeta0=None, df=None, dspan=None):
    """zeta = sigma^2 / 2 at the points of the integral matrix W, and d/dx (with dzeta0; with
    dspan, d span / d x, when the phase's range depends on x)."""
    zeta = zeta0 - span * (W @ f)
    if dzeta0 is None:
        return zeta, None
    dzeta = dzeta0[None, :] - span * (W @ df)
    if dspan is not None:
        dzeta = dzeta - (W @ f)[:, None] * dspan[None, :]
    return zeta, dzeta


def sigma_at(sign, zeta0, zeta, dzeta0=None, dzeta=None):
    """sigma = sign sqrt(2 zeta), zeta floored at ``ZETA_FLOOR * zeta0``, and d/dx."""
    floor = ZETA_FLOOR * max(zeta0, 1e-12)
    live = zeta > floor
    sigma = sign * np.sqrt(2.0 * np.where(live, zeta, floor))
    if dzeta is None:
        return sigma, None
    dfloor = (ZETA_FLOOR * dzeta0 if zeta0 > 1e-12 else 0.0 * dzeta0)[None, :]
    return sigma, np.where(live[:, None], dzeta, dfloor) / sigma[:, None]
