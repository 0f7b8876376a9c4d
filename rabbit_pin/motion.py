"""A motion sampled at grid points, its sensitivities to a decision vector, and the contact
inverse dynamics along it.

Every formulation (:mod:`rabbit_pin.formulations`) describes the step it optimizes by
:class:`Samples`: times, q, dq, ddq at grid points, and d(q, dq, ddq, t)/dx. The limit table
(:mod:`rabbit_pin.limits`) and the cost then need nothing else: their Jacobians follow from the
inverse dynamics' analytic derivatives by the chain rule (:func:`chain`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model import Biped, InverseDynamics
from .model.dynamics import inverse_dynamics_partials


@dataclass(frozen=True)
class Samples:
    """A step's motion at grid points.

    Attributes
    ----------
    points : (N,) array
        The grid points: times [s] (time polynomial) or phases in [0, 1].
    t : (N,) array [s]
    q, dq, ddq : (N, 5) arrays [rad, rad/s, rad/s^2]
    duration : float [s]
        The step's duration T (touch-down time).
    interior : (N,) bool array
        Strictly between lift-off and touch-down.
    jq, jdq, jddq : (N, 5, nx) arrays or None
        d q / d x, d dq / d x, d ddq / d x.
    dt_dx : (N, nx) array or None
        d t / d x (None: the times do not depend on x).
    dT_dx : (nx,) array or None
    foot_offset : float or None [m]
        Where the stance foot stands on its tread when that is a decision variable (None: the
        problem's ``stairs.foot_offset``); the stairs move with it.
    doffset_dx : (nx,) array or None
        d foot_offset / d x.
    """

    points: np.ndarray
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    duration: float
    interior: np.ndarray
    jq: np.ndarray | None = None
    jdq: np.ndarray | None = None
    jddq: np.ndarray | None = None
    dt_dx: np.ndarray | None = None
    dT_dx: np.ndarray | None = None
    foot_offset: float | None = None
    doffset_dx: np.ndarray | None = None


def chain(d_dq: np.ndarray, d_dv: np.ndarray, d_da: np.ndarray, s: Samples) -> np.ndarray:
    """d X / d x for X(q, dq, ddq) at the samples; (N, r, 5) partials -> (N, r, nx)."""
    return d_dq @ s.jq + d_dv @ s.jdq + d_da @ s.jddq  # batched matmul: 3-4x einsum's speed


def chain_all(partials: np.ndarray, s: Samples) -> np.ndarray:
    """d X / d x for X(q, dq, ddq) at the samples, from its partials side by side: (N, r, 15)
    = [d/dq | d/d dq | d/d ddq] -> (N, r, nx), one batched product (:func:`chain`'s result)."""
    return partials @ np.concatenate((s.jq, s.jdq, s.jddq), axis=1)


def chain_position(d_dq: np.ndarray, s: Samples) -> np.ndarray:
    """d X / d x for X(q) at the samples; (N, r, 5) -> (N, r, nx)."""
    return d_dq @ s.jq


@dataclass(frozen=True)
class Dynamics:
    """Contact inverse dynamics along samples, with d tau / d x and d grf / d x.

    Attributes
    ----------
    idd : InverseDynamics
    dtau_dx : (N, 5, nx) array or None
    dgrf_dx : (N, 2, nx) array or None
    d_dx : (N, 7, nx) array or None
        Both side by side, d (F_x, F_z, tau1..tau5) / dx, of which :meth:`along` makes
        ``dgrf_dx`` and ``dtau_dx`` views (None: not given).
    """

    idd: InverseDynamics
    dtau_dx: np.ndarray | None = None
    dgrf_dx: np.ndarray | None = None
    d_dx: np.ndarray | None = None

    @classmethod
    def along(cls, robot: Biped, stance: str, s: Samples, jac: bool) -> Dynamics:
        """The inverse dynamics at the samples, with d/dx if ``jac``: the chain rule of (grf,
        tau) through (q, dq, ddq) at once (:func:`chain_all`); dtau_dx and dgrf_dx are views of
        its (N, 7, nx) product."""
        if not jac:
            return cls(robot.inverse_dynamics(s.q, s.dq, s.ddq, stance))
        idd, partials = inverse_dynamics_partials(robot, s.q, s.dq, s.ddq, stance)
        d = chain_all(partials, s)  # rows (F_x, F_z, tau)
        return cls(idd, d[:, 2:], d[:, :2], d)
