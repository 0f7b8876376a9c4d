"""What a step costs in energy: the motors' mechanical work, the electrical energy of a motor
model, the cost of transport, and the smoothed integrands of the energy costs an optimizer
minimizes (``ClimbProblem.cost``; docs/energy.md).

**The motors' power.** u = (tau2..tau5) are generalized forces conjugate to the paper's
coordinates, not the motors' torques. The power of all generalized forces is tau . dq = tau_v
dq1 + sum_i u_i dq_{i+1}; the motors' power is the sum over the physical joints of joint torque
times joint rate, omega = A dq (the stance map's joint rows: for RABBIT stance knee = dq2,
stance hip = dq3, swing hip = -dq4, swing knee = dq5) and torque = (tau A^-1) (stance knee tau2 +
tau_v, stance hip tau3 + tau_v, swing hip -tau4, swing knee tau5). The two differ by tau_v times
the torso's pitch rate (the residual tau_v acts on the torso): P_motors = tau . dq - tau_v
dphi3. Here every power and work is the motors'.

**Per step**, on the samples given (the dense grid), by the trapezoid rule in time:

* positive work W+ = int sum_j max(p_j, 0) dt, absolute work |W| = int sum_j |p_j| dt, net
  work W = int sum_j p_j dt [J], p_j = torque_j omega_j;
* d: the distance the hip advances over the step, |hip(T) - hip(0)| in the stance frame (for
  a periodic step on uniform stairs hypot(tread, rise)), and its horizontal part;
* the mechanical cost of transport |W| / (m g d);
* with a motor model (:mod:`rabbit_pin.model.motors`): the electrical energy int sum_j P_j dt,
  P_j = (torque_j + friction_j) omega_j + R_j i_j^2 (or its positive part only, without
  regeneration), its copper and friction losses and its cost of transport E / (m g d).

**The costs** (``ClimbProblem.cost``): "torque" the paper's J = int sum u^2 dt; "work" |W|;
"electrical" E; "cot" |W| / (m g d). |p|, max(P, 0) and sign(omega) have kinks: the optimizer
sees them smoothed, |p| ~ sqrt(p^2 + eps^2) (never below |p|, at most eps above), max(P, 0) ~
(P + that) / 2 and sign(omega) ~ omega / sqrt(omega^2 + delta^2), with eps = smoothing x
the robot's power unit m g sqrt(g l) and delta = smoothing x its rate unit sqrt(g / l) (l the
leg's length), the smoothing continued to ``ClimbProblem.cost_smoothing``
(:data:`CONTINUATION`). What is reported (the metrics) is the exact value on the dense grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .errors import InvalidArgumentError, RobotSpecError

if TYPE_CHECKING:  # pragma: no cover
    from .model import Biped

#: ``ClimbProblem.cost``: what the optimizer minimizes.
COSTS = ("torque", "work", "electrical", "cot")
#: ``ClimbProblem.cost_smoothing``'s default: the last smoothing of the continuation, as a
#: fraction of the robot's power (and rate) unit (RABBIT: 1.1 W and 3.5e-3 rad/s).
COST_SMOOTHING = 1e-3
#: The continuation's smoothings (multiples of ``cost_smoothing``, largest first). From 100x
#: (110 W for RABBIT) the exact step's first stage failed (SLSQP's line search, the motion
#: pushed through the stairs); (10, 1) reached the same optima as (30, 3, 1) on the default,
#: periodic and exact climbs with fewer iterations.
CONTINUATION = (10.0, 1.0)
GRAVITY = 9.81
#: Gauss-Legendre nodes of an energy cost at least (its integrand has kinks): at the periodic
#: step's torque optimum 16 nodes put |W| 0.73 % below its dense-grid value, 32 nodes 0.08 %
#: above, 64 nodes 0.02 %; at its work optimum (found with 32 nodes) 32 nodes were 0.33 % off,
#: 64 nodes 0.01 %.
ENERGY_NODES = 64
#: The physical joints in the order of u (and of ``max_abs_u``).
JOINT_ROLES = ("stance knee", "stance hip", "swing hip", "swing knee")


def check_cost(cost: object, smoothing: object) -> None:
    """Refuse an unknown cost or a smoothing that is not a fraction in (0, 1]
    (InvalidArgumentError naming the field)."""
    if cost not in COSTS:
        raise InvalidArgumentError(f"cost={cost!r}; expected one of {COSTS}")
    ok = isinstance(smoothing, (int, float)) and not isinstance(smoothing, bool)
    if not ok or not 0.0 < smoothing <= 1.0:
        raise InvalidArgumentError(
            f"cost_smoothing={smoothing!r}; expected a fraction in (0, 1] of the robot's power "
            f"unit (default {COST_SMOOTHING})"
        )


def cost_nodes(problem, nodes: int | None = None) -> int:
    """Gauss-Legendre nodes of ``problem``'s cost: ``nodes`` (default ``problem.quadrature``)
    for the torque cost, and at least :data:`ENERGY_NODES` for an energy cost."""
    nodes = problem.quadrature if nodes is None else nodes
    return nodes if problem.cost == "torque" else max(nodes, ENERGY_NODES)


def require_motors(robot: Biped, cost: str) -> None:
    """Refuse the electrical cost for a robot without a motor model (RobotSpecError naming
    the robot's spec and what it needs)."""
    if cost == "electrical" and robot.motors is None:
        raise RobotSpecError(
            robot.spec_source,
            f"cost 'electrical' needs the motors of robot {robot.name!r}, and its spec has no "
            "[motors] table (a URDF has no motor data); expected a robot spec with one, e.g. "
            "--robot models/rabbit_motors.toml (illustrative values)",
        )


def units(robot: Biped, stance: str) -> tuple[float, float]:
    """The robot's power unit m g sqrt(g l) [W] and rate unit sqrt(g / l) [rad/s], l its
    stance leg's length (RABBIT: 1100 W and 3.5 rad/s)."""
    leg = robot.legs[stance]
    length = leg.femur_length + leg.tibia_length
    weight = robot.total_mass * GRAVITY
    return weight * float(np.sqrt(GRAVITY * length)), float(np.sqrt(GRAVITY / length))


# ------------------------------------------------------------------------------- joints
@dataclass(frozen=True)
class Joints:
    """The physical hip and knee joints of one stance, in :data:`JOINT_ROLES` order.

    Attributes
    ----------
    names : tuple of 4 str
        Their URDF names.
    torque_map : (5, 4) array
        Joint torques = tau @ torque_map (tau the generalized forces (N, 5), tau_v included).
    rate_map : (5, 4) array
        Joint rates = dq @ rate_map.
    """

    names: tuple[str, ...]
    torque_map: np.ndarray
    rate_map: np.ndarray

    @classmethod
    def of(cls, robot: Biped, stance: str) -> Joints:
        from .model import other_leg

        st, sw = robot.legs[stance], robot.legs[other_leg(stance)]
        names = (st.knee_joint, st.hip_joint, sw.hip_joint, sw.knee_joint)
        model = robot.model
        # angles = A q + angles0 is (pitch, joints in Pinocchio's order): q_pin[2:]
        cols = [model.idx_vs[model.getJointId(n)] - 2 for n in names]
        m = robot.stance_map(stance)
        return cls(names, m.A_inv[:, cols], m.A.T[:, cols])

    def motion(self, tau: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(joint torques, joint rates), each (N, 4) [N m, rad/s]."""
        return tau @ self.torque_map, dq @ self.rate_map


def hip_advance(robot: Biped, q_start: np.ndarray, q_end: np.ndarray, stance: str) -> np.ndarray:
    """hip(T) - hip(0) in the stance frame [m], (2,): how far the hip goes over the step."""
    hip = robot.points(np.array([q_start, q_end], dtype=float), stance)["hip"]
    return hip[1] - hip[0]


# ------------------------------------------------------------------------------- integrands
@dataclass(frozen=True)
class MotorArrays:
    """A motor model as arrays over :class:`Joints` (4,): friction and copper coefficients."""

    viscous: np.ndarray
    coulomb: np.ndarray
    copper: np.ndarray
    regeneration: bool

    @classmethod
    def of(cls, robot: Biped, joints: Joints) -> MotorArrays:
        ms = [robot.motors.joints[n] for n in joints.names]
        return cls(
            np.array([m.viscous for m in ms]),
            np.array([m.coulomb for m in ms]),
            np.array([m.copper for m in ms]),
            robot.motors.regeneration,
        )

    def power(self, torque: np.ndarray, rate: np.ndarray, sign: np.ndarray) -> tuple:
        """(electrical power P, friction torque, copper losses) per joint (N, 4), with
        ``sign`` the sign of the rate (or its smoothed value)."""
        friction = self.viscous * rate + self.coulomb * sign
        drive = torque + friction
        copper = self.copper * drive**2
        return drive * rate + copper, friction, copper


def soft_abs(p: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """sqrt(p^2 + eps^2) and its derivative: |p| smoothed, in [|p|, |p| + eps] (within
    eps^2 / (2 |p|) of |p| away from the kink)."""
    r = np.sqrt(p * p + eps * eps)
    return r, p / r


def integrand(cost: str, torque, rate, eps: float, delta: float, motors: MotorArrays | None):
    """The smoothed integrand f (N, 4) of an energy cost per joint and its partial derivatives
    df/dtorque, df/drate (N, 4): |torque rate| ("work", "cot") or the electrical power
    ("electrical"; its positive part without regeneration)."""
    if cost in ("work", "cot"):
        p = torque * rate
        f, df = soft_abs(p, eps)
        return f, df * rate, df * torque
    r = np.sqrt(rate * rate + delta * delta)
    sign, dsign = rate / r, delta * delta / r**3
    m = motors
    drive = torque + m.viscous * rate + m.coulomb * sign
    ddrive = m.viscous + m.coulomb * dsign  # d drive / d rate
    P = drive * rate + m.copper * drive**2
    dP_dt = rate + 2.0 * m.copper * drive
    dP_dr = ddrive * rate + drive + 2.0 * m.copper * drive * ddrive
    if m.regeneration:
        return P, dP_dt, dP_dr
    a, da = soft_abs(P, eps)
    dpos = 0.5 * (1.0 + da)
    return 0.5 * (P + a), dpos * dP_dt, dpos * dP_dr


# ------------------------------------------------------------------------------- metrics
def energy_metrics(robot: Biped, stance: str, t, q, dq, tau) -> dict:
    """The energy metrics of a step sampled at times t (N,) with q, dq (N, 5) and the
    generalized forces tau (N, 5) (tau_v first): see the module docstring. Keys:
    ``work_positive``, ``work_absolute``, ``work_net``, ``work_absolute_per_joint`` (4,) [J],
    ``hip_advance`` (2,) [m], ``distance``, ``distance_horizontal`` [m], ``cot_mechanical``;
    with a motor model ``electrical_drawn`` (int sum_j max(P_j, 0) dt), ``electrical_returned``
    (-int sum_j min(P_j, 0) dt, braking), ``electrical_energy`` (drawn minus returned with
    regeneration, else drawn), ``copper_loss``, ``friction_loss`` [J] and ``cot_electrical``."""
    joints = Joints.of(robot, stance)
    torque, rate = joints.motion(np.asarray(tau, dtype=float), np.asarray(dq, dtype=float))
    p = torque * rate
    t = np.asarray(t, dtype=float)

    def integral(values: np.ndarray) -> float:
        return float(np.trapezoid(values, t))

    advance = hip_advance(robot, q[0], q[-1], stance)
    d = float(np.hypot(*advance))
    mgd = robot.total_mass * GRAVITY * d
    out = {
        "work_positive": integral(np.maximum(p, 0.0).sum(axis=1)),
        "work_absolute": integral(np.abs(p).sum(axis=1)),
        "work_net": integral(p.sum(axis=1)),
        "work_absolute_per_joint": [integral(np.abs(p[:, j])) for j in range(4)],
        "hip_advance": [float(v) for v in advance],
        "distance": d,
        "distance_horizontal": float(advance[0]),
    }
    out["cot_mechanical"] = out["work_absolute"] / mgd if d > 0.0 else float("nan")
    if robot.motors is not None:
        m = MotorArrays.of(robot, joints)
        P, friction, copper = m.power(torque, rate, np.sign(rate))
        out["electrical_drawn"] = integral(np.maximum(P, 0.0).sum(axis=1))
        out["electrical_returned"] = -integral(np.minimum(P, 0.0).sum(axis=1))
        out["electrical_energy"] = out["electrical_drawn"] - (
            out["electrical_returned"] if m.regeneration else 0.0
        )
        out["copper_loss"] = integral(copper.sum(axis=1))
        out["friction_loss"] = integral((friction * rate).sum(axis=1))
        out["cot_electrical"] = out["electrical_energy"] / mgd if d > 0.0 else float("nan")
    return out


#: The metrics table's first row per cost: what the optimizer minimized, and its unit.
COST_LABELS = {
    "torque": "cost J [N^2 m^2 s]",
    "work": "cost |W|, smoothed, by quadrature [J]",
    "electrical": "cost E, smoothed, by quadrature [J]",
    "cot": "cost |W| / (m g d), smoothed, by quadrature",
}


def cost_row(cost: str, value: float) -> tuple[str, str, str]:
    """The metrics table's cost row: the cost minimized (:data:`COST_LABELS`) and its value."""
    return (COST_LABELS[cost], f"{value:.6g}", "-")


def energy_rows(metrics: dict) -> list[tuple[str, str, str]]:
    """The metrics table's energy rows (none for a solution.json from before them)."""
    m = metrics
    if "work_absolute" not in m:
        return []
    rows = [
        ("work per step: positive, absolute, net [J]",
         f"{m['work_positive']:.1f}, {m['work_absolute']:.1f}, {m['work_net']:.1f}", "-"),
        ("hip advance d, its horizontal part [m]",
         f"{m['distance']:.4f}, {m['distance_horizontal']:.4f}", "-"),
        ("mechanical COT |W| / (m g d)", f"{m['cot_mechanical']:.4f}", "-"),
    ]  # fmt: skip
    if "electrical_energy" in m:
        regen = m["electrical_energy"] < m["electrical_drawn"]
        rows.append(
            ("electrical energy [J]; COT E / (m g d)",
             f"{m['electrical_energy']:.1f}; {m['cot_electrical']:.4f}",
             f"braking {m['electrical_returned']:.1f} J {'returned' if regen else 'lost'}")
        )  # fmt: skip
    return rows
