"""Names and shapes shared by the model modules: stance legs, the paper's segments and points.

The paper's coordinates q = (q1..q5) are relative angles measured from the stance foot
(docs/coordinates.md): q = PHI_TO_Q @ phi, phi being the five segment pitches.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidArgumentError

STANCES = ("left", "right")
BASE_JOINTS = ("base_x", "base_z", "base_pitch")
#: Paper segment names, in the order of phi = (phi1..phi5).
SEGMENTS = ("stance_tibia", "stance_femur", "torso", "swing_femur", "swing_tibia")
#: q = L @ phi: q1 = phi1, q2 = phi1 - phi2, q3 = phi2 - phi3, q4 = phi3 - phi4, q5 = phi5 - phi4
PHI_TO_Q = np.array(
    [
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, -1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, -1.0, 0.0],
        [0.0, 0.0, 0.0, -1.0, 1.0],
    ]
)
#: Names accepted by :meth:`Biped.points` and :meth:`Biped.point_kinematics`.
PAPER_POINTS = (
    "stance_foot",
    "stance_knee",
    "stance_hip",
    "hip",
    "head",
    "swing_hip",
    "swing_knee",
    "swing_foot",
)


def as_samples(x: object, name: str, width: int) -> tuple[np.ndarray, bool]:
    """Return ``x`` as a float (N, width) array and whether it was one sample of shape (width,)."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 1 and a.shape[0] == width:
        out, single = a[None, :], True
    elif a.ndim == 2 and a.shape[1] == width:
        out, single = a, False
    else:
        raise InvalidArgumentError(
            f"{name} has shape {a.shape}; expected ({width},) for one sample or (N, {width})"
        )
    if not np.all(np.isfinite(out)):
        raise InvalidArgumentError(f"{name} contains NaN or infinite values")
    return out, single


def check_stance(stance: str) -> str:
    if stance not in STANCES:
        raise InvalidArgumentError(f"stance={stance!r}; expected one of {STANCES}")
    return stance


def other_leg(stance: str) -> str:
    return STANCES[1 - STANCES.index(check_stance(stance))]


def xz(v: np.ndarray) -> np.ndarray:
    """The sagittal-plane (x, z) part of a 3D vector."""
    return np.array([v[0], v[2]])
