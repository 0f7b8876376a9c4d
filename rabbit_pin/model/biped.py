"""A planar point-foot biped: the Pinocchio model, its legs and the paper's coordinates.

:class:`Biped` is the facade the rest of the package uses: coordinates (paper q <-> Pinocchio
q_pin), kinematics of the paper's points, contact dynamics and the impact map. It is built from a
URDF by :func:`rabbit_pin.model.build.build_planar_model`; :mod:`rabbit_pin.model.load` has the
loaders.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import InvalidArgumentError
from .build import build_planar_model
from .coordinates import BASE_JOINTS, PAPER_POINTS, as_samples, check_stance, other_leg
from .dynamics import (
    ForwardDynamics,
    InverseDynamics,
    forward_dynamics,
    inverse_dynamics,
)
from .impact import Impact, impact
from .kinematics import perp
from .maps import StanceMap
from .motors import Motors
from .urdf import JointLimits, lock_joints, read_urdf


@dataclass(frozen=True)
class PointKinematics:
    """Position, velocity and Jacobian of a point in the stance frame (paper coordinates).

    Attributes
    ----------
    position : (..., 2) array [m]
    velocity : (..., 2) array [m/s], or None if no dq was given
    jacobian : (..., 2, 5) array, d position / d q
    """

    position: np.ndarray
    velocity: np.ndarray | None
    jacobian: np.ndarray


class Biped:
    """A planar point-foot biped: Pinocchio model, legs, limits and the paper's coordinates.

    Build it with :func:`load_rabbit` or :func:`load_biped`.

    Attributes
    ----------
    urdf_path : pathlib.Path
    model : pinocchio.Model
        Planar floating base (``base_x``, ``base_z``, ``base_pitch``) plus the URDF's joints.
    visual_model : pinocchio.GeometryModel
        The URDF's visual geometry, attached to ``model``.
    legs : dict[str, Leg]
        ``"left"`` and ``"right"``.
    head_frame : str or None
        The frame that ends the torso segment (None: the torso COM direction is used).
    torso_length : float [m]
        Hip (midpoint of the hip centres) to head.
    torso_mass, total_mass : float [kg]
    joint_limits : dict[str, JointLimits]
        Per actuated joint, from the URDF.
    planar_points : PlanarPoints
        Closed-form kinematics of the model's points relative to the base origin.
    name : str
        Built-in name, spec or URDF stem (the URDF's robot name otherwise).
    lock : dict[str, float]
        Joints locked at angles [rad] (removed from the model).
    limit_defaults : dict
        The robot spec's defaults for :class:`~rabbit_pin.problem.Limits`.
    spec_source : str
        Where those came from (spec file, "built-in" or the URDF), for error messages.
    knee_direction : float
        +1 if the knees bend forward (human-like, q2, q5 >= 0), -1 backward.
    motors : Motors or None
        The robot spec's motor model (:mod:`rabbit_pin.model.motors`); None: no motor data.
    fingerprint : str
        A hash of the robot's physics (:mod:`rabbit_pin.model.identity`): equal for two
        robots with the same model, limits, locks and legs, whatever their file or name.
    """

    def __init__(
        self,
        urdf_path: str | Path,
        legs: Mapping[str, tuple[str, str, str]] | None = None,
        head_frame: str | None = None,
        lock: Mapping[str, float] | None = None,
        name: str | None = None,
        limit_defaults: Mapping | None = None,
        knee_direction: float = 1.0,
        spec_source: str | None = None,
        motors: Motors | None = None,
    ) -> None:
        tree = read_urdf(urdf_path)
        self.urdf_path = tree.path
        self.lock = dict(lock or {})
        if self.lock:
            tree = lock_joints(tree, self.lock)
        built = build_planar_model(tree, self.lock, legs, head_frame)
        self.model, self.visual_model = built.model, built.visual_model
        self.name = name or self.model.name
        self.limit_defaults = dict(limit_defaults or {})
        self.spec_source = str(spec_source or urdf_path)
        if knee_direction not in (1.0, -1.0):
            raise InvalidArgumentError(f"knee_direction={knee_direction!r}; expected 1 or -1")
        self.knee_direction = float(knee_direction)
        self.data = self.model.createData()
        self.joint_limits: dict[str, JointLimits] = dict(tree.limits)
        self.total_mass = float(pin.computeTotalMass(self.model))
        self.axes = built.axes
        self.legs = built.legs
        self.head_frame = built.head_frame
        self.planar_points = built.planar_points
        self._maps = built.maps
        if motors is not None:
            motors.check_joints(
                tuple(j for g in self.legs.values() for j in (g.hip_joint, g.knee_joint))
            )
        self.motors = motors
        self.torso_mass = float(self.model.inertias[self.model.getJointId("base_pitch")].mass)
        p = self.planar_points.positions(np.zeros((1, self.model.nv - 2)))[0]
        self.torso_length = float(
            np.linalg.norm(p[self.planar_points.index("head")] - p[self.planar_points.index("hip")])
        )

    # ------------------------------------------------------------------ description
    @cached_property
    def fingerprint(self) -> str:
        """The hash of this robot's physics (:func:`rabbit_pin.model.identity.fingerprint`)."""
        from .identity import fingerprint

        return fingerprint(self)

    def __repr__(self) -> str:
        return f"Biped({self.model.name!r}, {self.urdf_path}, mass={self.total_mass:.3f} kg)"

    def summary(self) -> str:
        """A human-readable description of the model (what ``rabbit-pin info`` prints)."""
        lines = [
            f"robot      {self.model.name}  ({self.urdf_path})",
            f"pinocchio  nq={self.model.nq} nv={self.model.nv}  base: " + ", ".join(BASE_JOINTS),
            f"mass       total {self.total_mass:.3f} kg, torso {self.torso_mass:.3f} kg, "
            f"torso length {self.torso_length:.4f} m (head frame: {self.head_frame})",
        ]
        for leg in self.legs.values():
            lines.append(
                f"{leg.name:<6}     hip {leg.hip_joint!r}  knee {leg.knee_joint!r}  foot "
                f"{leg.foot_frame!r}; femur {leg.femur_length:.4f} m {leg.femur_mass:.3f} kg, "
                f"tibia {leg.tibia_length:.4f} m {leg.tibia_mass:.3f} kg"
            )
        lines.append("limits     joint          lower   upper  effort  velocity")
        for name, lim in self.joint_limits.items():
            lines.append(
                f"           {name:<12} {lim.lower:7.3f} {lim.upper:7.3f} {lim.effort:7.1f} "
                f"{lim.velocity:8.2f}"
            )
        return "\n".join(lines)

    def stance_map(self, stance: str) -> StanceMap:
        return self._maps[check_stance(stance)]

    # ------------------------------------------------------------------ coordinates
    def joint_angles(self, q: np.ndarray, stance: str = "left") -> np.ndarray:
        """Pinocchio's pitch and joint angles, q_pin[2:], (N, n) for paper q (N, 5)."""
        m = self.stance_map(stance)
        return q @ m.A.T + m.angles0

    def configuration(
        self, q: object, stance: str = "left", foot: object = (0.0, 0.0)
    ) -> np.ndarray:
        """Pinocchio configuration for paper coordinates with the stance foot at ``foot``.

        Parameters
        ----------
        q : (5,) or (N, 5) array [rad]
        stance : "left" or "right"
        foot : (2,) array [m]
            World (x, z) of the stance foot.

        Returns
        -------
        (nq,) or (N, nq) array
        """
        qs, single = as_samples(q, "q", 5)
        angles = self.joint_angles(qs, stance)
        foot_rel = self._point(angles, self.stance_map(stance).point_names["stance_foot"])
        base = np.asarray(foot, dtype=float)[None, :] - foot_rel
        out = np.concatenate((base, angles), axis=1)
        return out[0] if single else out

    def velocity(self, q: object, dq: object, stance: str = "left") -> np.ndarray:
        """Pinocchio velocity for paper (q, dq), the stance foot at rest. (nv,) or (N, nv)."""
        qs, single = as_samples(q, "q", 5)
        dqs, _ = as_samples(dq, "dq", 5)
        v = self._velocity(qs, dqs, stance)
        return v[0] if single else v

    def acceleration(self, q: object, dq: object, ddq: object, stance: str = "left") -> np.ndarray:
        """Pinocchio acceleration for paper (q, dq, ddq), stance foot acceleration zero."""
        qs, single = as_samples(q, "q", 5)
        dqs, _ = as_samples(dq, "dq", 5)
        ddqs, _ = as_samples(ddq, "ddq", 5)
        m = self.stance_map(stance)
        angles, dth, ddth = self.joint_angles(qs, stance), dqs @ m.A.T, ddqs @ m.A.T
        k = self.planar_points.index(m.point_names["stance_foot"])
        terms = self.planar_points.terms(angles)
        jac = self.planar_points.jacobians(angles, terms)[:, k]
        bias = self.planar_points.bias_accelerations(angles, dth, terms)[:, k]
        a_base = -(np.einsum("nij,nj->ni", jac, ddth) + bias)
        a = np.concatenate((a_base, ddth), axis=1)
        return a[0] if single else a

    def paper_coordinates(
        self, q_pin: object, v_pin: object | None = None, stance: str = "left"
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Paper (q, dq) for a Pinocchio state, seen from ``stance``.

        ``dq`` is computed from the angle rates only (it assumes the stance foot at rest);
        None if ``v_pin`` is None.
        """
        nq = self.model.nq
        qp, single = as_samples(q_pin, "q_pin", nq)
        m = self.stance_map(stance)
        q = (qp[:, 2:] - m.angles0) @ m.A_inv.T
        dq = None
        if v_pin is not None:
            vp, _ = as_samples(v_pin, "v_pin", nq)
            dq = vp[:, 2:] @ m.A_inv.T
        if single:
            return q[0], (None if dq is None else dq[0])
        return q, dq

    def relabel(self, q: object, stance: str = "left") -> np.ndarray:
        """The same posture in the coordinates of the other stance leg (CONVENTIONS' q+).

        For RABBIT this is ``(phi5, q5, -q4, -q3, q2)``.
        """
        qs, single = as_samples(q, "q", 5)
        qn, _ = self.paper_coordinates(self.configuration(qs, stance), None, other_leg(stance))
        return qn[0] if single else qn

    # ------------------------------------------------------------------ kinematics
    def points(self, q: object, stance: str = "left") -> dict[str, np.ndarray]:
        """Positions in the stance frame (stance foot at the origin) of :data:`PAPER_POINTS`.

        Returns
        -------
        dict name -> (2,) or (N, 2) array [m]
        """
        qs, single = as_samples(q, "q", 5)
        m = self.stance_map(stance)
        pos = self.planar_points.positions(self.joint_angles(qs, stance))
        foot = pos[:, self.planar_points.index(m.point_names["stance_foot"])]
        out = {}
        for name in PAPER_POINTS:
            p = pos[:, self.planar_points.index(m.point_names[name])] - foot
            out[name] = p[0] if single else p
        return out

    def point_kinematics(
        self, name: str, q: object, dq: object | None = None, stance: str = "left"
    ) -> PointKinematics:
        """Position, velocity and Jacobian (w.r.t. paper q) of one of :data:`PAPER_POINTS`."""
        qs, single = as_samples(q, "q", 5)
        (out,) = self.points_kinematics((name,), qs, stance)
        velocity = None
        if dq is not None:
            dqs, _ = as_samples(dq, "dq", 5)
            velocity = np.einsum("nij,nj->ni", out.jacobian, dqs)
        if single:
            return PointKinematics(
                out.position[0], None if velocity is None else velocity[0], out.jacobian[0]
            )
        return PointKinematics(out.position, velocity, out.jacobian)

    def points_kinematics(
        self, names: tuple[str, ...], q: np.ndarray, stance: str = "left"
    ) -> tuple[PointKinematics, ...]:
        """Position and Jacobian of several of :data:`PAPER_POINTS` at samples q (N, 5), from
        one evaluation of the chain's terms (no velocity)."""
        for name in names:
            if name not in PAPER_POINTS:
                raise InvalidArgumentError(f"point {name!r}; expected one of {PAPER_POINTS}")
        m = self.stance_map(stance)
        pp = self.planar_points
        terms = pp.terms(self.joint_angles(q, stance))  # (N, K, 2)
        pterms = np.swapaxes(perp(terms), 1, 2)  # (N, 2, K)
        rows = pp.angle_rows @ m.A  # (K, 5)
        f = pp.index(m.point_names["stance_foot"])
        out = []
        for name in names:
            # the point minus the stance foot: one signed incidence row over the terms
            d = pp.incidence[pp.index(m.point_names[name])] - pp.incidence[f]  # (K,)
            position = np.einsum("k,nki->ni", d, terms)
            out.append(PointKinematics(position, None, (pterms * d) @ rows))
        return tuple(out)

    def swing_foot(self, q: object, dq: object | None = None, stance: str = "left"):
        """Swing-foot position, velocity and Jacobian in the stance frame."""
        return self.point_kinematics("swing_foot", q, dq, stance)

    # ------------------------------------------------------------------ dynamics
    def inverse_dynamics(
        self, q: object, dq: object, ddq: object, stance: str = "left", derivatives: bool = False
    ) -> InverseDynamics:
        """Contact inverse dynamics; see :mod:`rabbit_pin.model.dynamics`."""
        return inverse_dynamics(self, q, dq, ddq, stance, derivatives)

    def forward_dynamics(
        self, q: object, dq: object, u: object, stance: str = "left", tau_v: object = 0.0
    ) -> ForwardDynamics:
        """Single-support forward dynamics; see :mod:`rabbit_pin.model.dynamics`."""
        return forward_dynamics(self, q, dq, u, stance, tau_v)

    def impact(self, q: object, dq: object, stance: str = "left") -> Impact:
        """Swing-foot strike and relabeling; see :func:`rabbit_pin.model.dynamics.impact`."""
        return impact(self, q, dq, stance)

    # ------------------------------------------------------------------ internals
    def _point(self, angles: np.ndarray, model_point: str) -> np.ndarray:
        return self.planar_points.positions(angles)[:, self.planar_points.index(model_point)]

    def _velocity(self, q: np.ndarray, dq: np.ndarray, stance: str) -> np.ndarray:
        m = self.stance_map(stance)
        angles, dth = self.joint_angles(q, stance), dq @ m.A.T
        k = self.planar_points.index(m.point_names["stance_foot"])
        jac = self.planar_points.jacobians(angles)[:, k]
        return np.concatenate((-np.einsum("nij,nj->ni", jac, dth), dth), axis=1)
