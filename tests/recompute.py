"""Every reported metric of a sampled RABBIT step, recomputed by routes independent of the
package: the sympy model (``reference_model.py``) for the torques, tau_v, the ground force and
the impact; the stair surface as a polyline of its own for every distance; the URDF's joint
limits read from the file; plain loops for the quadrature. Only the definitions are shared
(they are the documentation's: ``rabbit_pin.solution.metrics`` and CONVENTIONS.md).

:func:`recompute` returns a dict with the keys of ``metrics`` and :func:`assert_metrics_match`
compares the two key by key, so a metric taken on another grid, with a sign or an abs lost, or
over the wrong samples fails by name.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from reference_model import ReferenceBiped

import rabbit_pin as rp

G = 9.81
URDF = Path(__file__).resolve().parent.parent / "models" / "rabbit.urdf"


# ---------------------------------------------------------------------- the stairs, on its own
def stair_polyline(tread: float, rise: float, first: int, last: int) -> tuple:
    """The stair surface from tread ``first`` to ``last`` as segments (a, b), (K, 2) each:
    every tread top and the riser after it (CONVENTIONS: tread j is x in [(j-1/2)w, (j+1/2)w]
    at z = j h)."""
    a, b = [], []
    for j in range(first, last + 1):
        lo, hi = (j - 0.5) * tread, (j + 0.5) * tread
        a += [(lo, j * rise), (hi, j * rise)]
        b += [(hi, j * rise), (hi, (j + 1) * rise)]
    return np.array(a), np.array(b)


def _window(p: np.ndarray, tread: float, rise: float) -> tuple[int, int]:
    """Treads that hold every surface point as near to a point of p as the tread under it."""
    j = np.round(p[..., 0] / tread)
    radius = np.abs(p[..., 1] - rise * j) + abs(rise) + tread
    first = int(np.floor(np.min(p[..., 0] - radius) / tread)) - 1
    last = int(np.ceil(np.max(p[..., 0] + radius) / tread)) + 1
    return first, last


def inside(p: np.ndarray, tread: float, rise: float) -> np.ndarray:
    """Whether points (..., 2) are strictly inside the solid (below their tread's top)."""
    return p[..., 1] < rise * np.floor(p[..., 0] / tread + 0.5)


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances of points (M, 2) to segments (K, 2) -> (M, K)."""
    ab = b - a
    s = np.clip(((p[:, None] - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
    return np.linalg.norm(p[:, None] - (a + s[..., None] * ab), axis=-1)


def point_distance(p: np.ndarray, tread: float, rise: float) -> np.ndarray:
    """Signed distance of points (..., 2) to the stairs: the distance to the surface polyline,
    negative inside."""
    p = np.asarray(p, float)
    flat = p.reshape(-1, 2)
    a, b = stair_polyline(tread, rise, *_window(flat, tread, rise))
    d = _point_segment(flat, a, b).min(axis=1)
    return np.where(inside(flat, tread, rise), -d, d).reshape(p.shape[:-1])


def _crosses(p, q, a, b) -> np.ndarray:
    """Whether segments [p, q] (M, 2) and [a, b] (K, 2) intersect -> (M, K)."""

    def orient(u, v, w):
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) - (v[..., 1] - u[..., 1]) * (
            w[..., 0] - u[..., 0]
        )

    P, Q, A, B = p[:, None], q[:, None], a[None], b[None]
    return (orient(P, Q, A) * orient(P, Q, B) <= 0) & (orient(A, B, P) * orient(A, B, Q) <= 0)


def segment_distance(p: np.ndarray, q: np.ndarray, tread: float, rise: float) -> tuple:
    """Signed distance of segments [p, q] (N, 2) to the stairs, and how far from the exact
    value it can be [m] (N,): exact (0) when the segment stays out of the solid (the least
    distance between it and a surface segment, 0 where they touch); for a segment that cuts
    in, the least signed distance over 2001 points of it (1-Lipschitz: within half their
    spacing, 1/4000 of its length)."""
    p, q = np.atleast_2d(p), np.atleast_2d(q)
    a, b = stair_polyline(tread, rise, *_window(np.concatenate((p, q)), tread, rise))
    ends = np.minimum(_point_segment(p, a, b).min(axis=1), _point_segment(q, a, b).min(axis=1))
    verts = np.concatenate((a, b))  # every surface vertex against every segment
    ab = q - p
    s = ((verts[:, None] - p) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300)
    foot = p + np.clip(s, 0.0, 1.0)[..., None] * ab
    corners = np.linalg.norm(verts[:, None] - foot, axis=-1).min(axis=0)
    out = np.where(_crosses(p, q, a, b).any(axis=1), 0.0, np.minimum(ends, corners))
    pts = p[:, None] + np.linspace(0.0, 1.0, 2001)[None, :, None] * ab[:, None]
    cut = inside(pts, tread, rise).any(axis=1)
    if cut.any():
        out[cut] = point_distance(pts[cut], tread, rise).min(axis=1)
    return out, np.where(cut, np.hypot(*ab.T) / 4000, 0.0)


# ---------------------------------------------------------------------- the URDF, on its own
def urdf_joint_limits(path: Path = URDF) -> dict[str, tuple[float, float]]:
    """name -> (lower, upper) [rad] of every revolute joint, read from the file."""
    out = {}
    for joint in ET.parse(path).getroot().iter("joint"):
        lim = joint.find("limit")
        if joint.get("type") == "revolute" and lim is not None:
            out[joint.get("name")] = (float(lim.get("lower")), float(lim.get("upper")))
    return out


def physical_joint_angles(q: np.ndarray, stance: str) -> dict[str, np.ndarray]:
    """CONVENTIONS' physical joints: stance hip = q3, stance knee = q2, swing hip = -q4,
    swing knee = q5 (joint name -> (N,) angles)."""
    swing = "right" if stance == "left" else "left"
    return {
        f"{stance}_hip": q[:, 2],
        f"{stance}_knee": q[:, 1],
        f"{swing}_hip": -q[:, 3],
        f"{swing}_knee": q[:, 4],
    }


# ---------------------------------------------------------------------- every metric
def trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    return float(sum(0.5 * (t[i + 1] - t[i]) * (y[i] + y[i + 1]) for i in range(len(t) - 1)))


def recompute(
    ref: ReferenceBiped, problem: rp.ClimbProblem, t, q, dq, ddq, extra: dict | None = None
) -> dict:
    """Every metric of ``rabbit_pin.solution.metrics`` for RABBIT's samples, independently."""
    lim, T, st = problem.limits, problem.duration, problem.stairs
    w, h = st.tread, st.rise
    tau, grf = ref.inverse_dynamics_batch(q, dq, ddq)
    u, tau_v, fx, fz = tau[:, 1:], tau[:, 0], grf[:, 0], grf[:, 1]
    pts = [ref.points(qi) for qi in q]
    P = {k: np.array([p[k] for p in pts]) for k in pts[0]}
    segments = {
        "stance tibia": ("stance_foot", "stance_knee"),
        "stance femur": ("stance_knee", "hip"),
        "torso": ("hip", "head"),
        "swing femur": ("hip", "swing_knee"),
        "swing tibia": ("swing_foot", "swing_knee"),
    }
    measured = {name: segment_distance(P[a], P[b], w, h) for name, (a, b) in segments.items()}
    dist = {name: d for name, (d, _) in measured.items()}
    error = max(float(e.max()) for _, e in measured.values())
    interior = (t > 0.0) & (t < T)
    ramp = lim.clearance_ramp * T
    full = (t >= ramp) & (t <= T - ramp)
    need = lim.clearance * np.clip(np.minimum(t, T - t) / ramp, 0.0, 1.0)
    clear = dist["swing tibia"]
    body = {k: float(v[interior].min() if k == "swing tibia" else v.min()) for k, v in dist.items()}
    worst_segment = min(body, key=body.get)
    # joint ranges: the URDF's, and limits.knee on q2 and q5
    ranges = urdf_joint_limits()
    values = [(a, *ranges[j]) for j, a in physical_joint_angles(q, problem.stance).items()]
    if lim.knee is not None:
        values += [(q[:, 1], *lim.knee), (q[:, 4], *lim.knee)]
    slack = min(float(np.min(np.minimum(a - lo, hi - a))) for a, lo, hi in values)
    beyond = max(float(np.max(np.maximum(lo - a, a - hi))) for a, lo, hi in values)
    # normalized range by range, over its width (as the optimizer's rows are)
    beyond_normalized = max(float(np.max(np.maximum(lo - a, a - hi))) / (hi - lo)
                            for a, lo, hi in values)  # fmt: skip
    # the strike at the end: the sympy model's impulse and post-impact velocity, relabeled
    dq7, impulse = ref.impact(q[-1], dq[-1])
    d = dq7[2:]
    dq_plus = np.array([d[0] - d[1] - d[2] - d[3] + d[4], d[4], -d[3], -d[2], d[1]])
    pushing = fz > 0.0
    violations = {
        "torque": max(0.0, float(np.abs(u).max()) - lim.torque),
        "speed": max(0.0, float(np.abs(dq).max()) - lim.speed),
        "friction": max(0.0, float(np.max(np.abs(fx) - lim.mu * fz))),
        "normal": max(0.0, lim.normal_force - float(fz.min())),
        "clearance": max(0.0, float(np.max((need - clear)[interior]))) if interior.any() else 0.0,
        "joint_range": max(0.0, beyond),
        "body": max(0.0, -body[worst_segment]),
    }
    if problem.zero_dynamics in ("bound", "exact"):
        bound = lim.tau_v if problem.zero_dynamics == "bound" else 1e-6
        violations["tau_v"] = max(0.0, float(np.abs(tau_v).max()) - bound)
    if problem.periodic:
        violations["periodicity"] = float(np.abs(dq[0] - dq_plus).max())
        violations["impact"] = max(0.0, 1e-3 - impulse[1], abs(impulse[0]) - lim.mu * impulse[1])
        violations["liftoff"] = max(0.0, 0.01 - dq7[1])
    for key, value in (extra or {}).items():
        violations[key] = abs(value)
    weight = rp.load_rabbit().total_mass
    scales = {
        "torque": lim.torque,
        "speed": lim.speed,
        "friction": weight * G,
        "normal": weight * G,
        "clearance": max(lim.clearance, 1e-3),
        "body": max(lim.clearance, 1e-3),
        "impact": weight,
    }
    normalized = {k: v / scales.get(k, 1.0) for k, v in violations.items()}
    normalized["joint_range"] = max(0.0, beyond_normalized)
    return {
        "max_abs_u": np.abs(u).max(axis=0).tolist(),
        "max_abs_u_all": float(np.abs(u).max()),
        "max_abs_dq": float(np.abs(dq).max()),
        "max_friction": float(np.max(np.abs(fx[pushing]) / fz[pushing])),
        "min_fz": float(fz.min()),
        "max_abs_tau_v": float(np.abs(tau_v).max()),
        "min_clearance": float(clear[full].min()) if full.any() else float("nan"),
        "min_clearance_slack": float((clear - need)[interior].min()) if interior.any() else 0.0,
        "min_body_clearance": body[worst_segment],
        "min_body_clearance_segment": worst_segment,
        "body_clearance": body,
        "joint_range_slack": slack,
        "boundary_error": max(
            float(np.abs(q[0] - np.array(problem.q_start)).max()),
            float(np.abs(q[-1] - np.array(problem.q_end)).max()),
        ),
        "cost_trapezoid": trapezoid(np.sum(u**2, axis=1), t),
        "periodicity_residual": float(np.abs(dq[0] - dq_plus).max()),
        "impact_impulse": [float(impulse[0]), float(impulse[1])],
        "impact_friction": float(abs(impulse[0]) / impulse[1]) if impulse[1] > 0 else np.inf,
        "liftoff_speed": float(dq7[1]),
        **(extra or {}),
        "violations": violations,
        "normalized_violations": normalized,
        "max_violation": float(max(normalized.values())),
        # not a metric: how near the distances above are to the exact ones [m]
        "distance_tolerance": max(1e-9, 1.01 * error),
    }


#: Distances [m], compared within ``distance_tolerance``.
DISTANCES = ("min_clearance", "min_clearance_slack", "min_body_clearance")


def assert_metrics_match(got: dict, want: dict, what: str = "") -> None:
    """``got`` (the package's metrics) against :func:`recompute`'s ``want``, key by key: the
    same keys, numbers within 1e-9 relative (the two models agree to ~1e-13), distances
    within ``want["distance_tolerance"]``. Keys only the package reports (e.g.
    ``cost_quadrature``, the formulation's) are not compared here."""
    want = dict(want)
    dtol = want.pop("distance_tolerance")
    missing = set(want) - set(got)
    assert not missing, f"{what}: metrics not reported: {sorted(missing)}"

    def close(a, b, key, atol=1e-9):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=atol, err_msg=f"{what}: {key}")

    for key, value in want.items():
        if key in ("violations", "normalized_violations"):
            assert set(got[key]) == set(value), f"{what}: {key} has {sorted(got[key])}"
            for k, v in value.items():
                scale = 1.0 if key == "violations" else 1e-3  # body, clearance: / 1 mm at least
                close(
                    got[key][k],
                    v,
                    f"{key}[{k}]",
                    dtol / scale if k in ("body", "clearance") else 1e-9,
                )
        elif key == "body_clearance":
            assert set(got[key]) == set(value), f"{what}: segments {sorted(got[key])}"
            for k, v in value.items():
                close(got[key][k], v, f"body_clearance[{k}]", dtol)
        elif key == "min_body_clearance_segment":
            seg = got[key]
            assert got["body_clearance"][seg] == got["min_body_clearance"], f"{what}: {key}"
        elif key in DISTANCES:
            close(got[key], value, key, dtol)
        elif key == "max_violation":
            close(got[key], value, key, max(1e-9, dtol / 1e-3))
        else:
            close(got[key], value, key)
