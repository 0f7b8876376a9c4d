"""The stair-climbing optimal control problem: stairs, timing, limits, boundary configurations.

Problems are frozen dataclasses that hold numbers only; :mod:`rabbit_pin.formulations`
turn one into cost and constraint functions for a given robot, and
:func:`~rabbit_pin.solver.solve` runs the optimizer.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from .arguments import finite, flag, instance, integer, reals
from .errors import InvalidArgumentError, RobotSpecError
from .model import Biped, check_stance, other_leg
from .stairs import Stairs

#: The paper's Table 2 (stance leg = the leading leg, on the middle tread), rad.
TABLE2_START = (0.2618, 1.3140, -1.2267, -0.0219, 0.0)
TABLE2_END = (0.1964, 0.0, 0.0219, 1.2267, 1.3140)
ZERO_DYNAMICS_MODES = ("bound", "collocation", "exact")
#: Bounds of a problem's sizes and limits (each refusal says why): the dense grid's points,
#: (samples - 1) * dense_factor + 1; the longest step [s] (1e200 s overflowed the cost); the
#: smallest positive limit, in its units; the shortest clearance ramp, a fraction of T.
MAX_DEGREE, MAX_SAMPLES, MAX_QUADRATURE, MAX_DENSE_POINTS = 30, 2001, 200, 10_001
MAX_DURATION, MIN_LIMIT, MIN_RAMP = 100.0, 1e-6, 1e-3


@dataclass(frozen=True)
class Limits:
    """Path limits of one step.

    Attributes
    ----------
    torque : float [N m]
        |u_i| <= torque (the paper: 150).
    speed : float [rad/s]
        |dq_i| <= speed for all five paper coordinates (the paper: 10).
    mu : float
        Friction available: |F_x| <= mu F_z (the paper's required friction: 0.69).
    normal_force : float [N]
        F_z >= normal_force > 0: the stance foot stays pressed.
    tau_v : float [N m]
        |tau_v| <= tau_v at the optimizer's samples (zero-dynamics mode "bound").
    clearance : float [m]
        Swing foot and tibia clear the stairs by this margin between lift-off and touch-down.
    clearance_ramp : float
        Fraction of T over which the required clearance ramps from 0 (at lift-off and
        touch-down, where the foot is on a tread) to ``clearance``.
    knee : (float, float) or None [rad]
        Range of the knee flexions q2 and q5; None takes the URDF's knee range (for RABBIT
        [0, 2.4]: no hyperextension). Every joint is also kept in its URDF range.
    """

    torque: float = 150.0
    speed: float = 10.0
    mu: float = 0.69
    normal_force: float = 10.0
    tau_v: float = 1.0
    clearance: float = 0.02
    clearance_ramp: float = 0.1
    knee: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name != "knee":
                finite(f"limits.{f.name}", getattr(self, f.name))
        for name in ("torque", "speed", "mu", "normal_force", "tau_v"):
            if getattr(self, name) <= 0.0:
                raise InvalidArgumentError(
                    f"limits.{name}={getattr(self, name)}; expected a positive value"
                )
            if getattr(self, name) < MIN_LIMIT:
                raise InvalidArgumentError(
                    f"limits.{name}={getattr(self, name)}; expected at least {MIN_LIMIT:g} (the "
                    "optimizer's rows are divided by their limit: smaller ones overflow)"
                )
        if self.clearance < 0.0:
            raise InvalidArgumentError(f"limits.clearance={self.clearance}; expected >= 0")
        if not 0.0 < self.clearance_ramp < 0.5:
            raise InvalidArgumentError(
                f"limits.clearance_ramp={self.clearance_ramp}; expected a fraction in (0, 0.5)"
            )
        if self.clearance_ramp < MIN_RAMP:
            raise InvalidArgumentError(
                f"limits.clearance_ramp={self.clearance_ramp}; expected at least {MIN_RAMP:g} "
                "(a ramp shorter than 0.1 % of the step is a jump no grid resolves)"
            )
        if self.knee is not None:
            lo, hi = reals(
                "limits.knee", self.knee, 2, "None or (lower, upper) knee flexions [rad]"
            )
            if not lo < hi:
                raise InvalidArgumentError(f"limits.knee={self.knee}; expected lower < upper")
            object.__setattr__(self, "knee", (lo, hi))


def limits_for(robot: Biped, **overrides) -> Limits:
    """Limits for ``robot``: torque and speed from its URDF, the rest from its spec.

    ``torque`` is the smallest ``<limit effort>`` and ``speed`` the smallest ``<limit
    velocity>`` of its four hips and knees (RABBIT: 150 N m and 10 rad/s, all equal; the speed
    bound applies to all five paper rates, as in the paper). The joint ranges are always taken
    from the URDF by the transcription. Other fields come from the robot spec's ``[limits]``
    (``robot.limit_defaults``), then ``overrides`` (None values are ignored).
    """
    _check_robot(robot)
    joints = [j for leg in robot.legs.values() for j in (leg.hip_joint, leg.knee_joint)]
    valid = [f.name for f in fields(Limits)]
    unknown = sorted(set(robot.limit_defaults) - set(valid))
    if unknown:
        raise RobotSpecError(
            robot.spec_source, f"[limits] has unknown keys {unknown}; expected some of {valid}"
        )
    bad = sorted(set(overrides) - set(valid))
    if bad:
        raise TypeError(f"limits_for() got unknown limits {bad}; expected some of {valid}")
    values = {
        "torque": min(robot.joint_limits[j].effort for j in joints),
        "speed": min(robot.joint_limits[j].velocity for j in joints),
        **robot.limit_defaults,
    }
    try:  # a bad value in the robot spec names the spec
        Limits(**values)
    except InvalidArgumentError as exc:
        raise RobotSpecError(robot.spec_source, f"[limits]: {exc}") from None
    values.update({k: v for k, v in overrides.items() if v is not None})
    return Limits(**values)


def _check_robot(robot) -> None:
    instance("robot", robot, Biped, "a rabbit_pin.Biped (rabbit_pin.load_biped('rabbit'))")


@dataclass(frozen=True)
class ClimbProblem:
    """One single-support step over stairs, from ``q_start`` to ``q_end`` in ``duration``.

    Attributes
    ----------
    stairs : Stairs
    duration : float [s]
        Step duration T (the paper: 0.5).
    degree : int
        Polynomial degree n of every q_k(t) (the paper: 4).
    q_start, q_end : 5-tuples [rad]
        Boundary configurations (paper coordinates, stance foot on the middle tread).
    limits : Limits
    stance : str
        The stance leg of this step, "left" or "right".
    samples : int
        Uniform samples of [0, T] at which the path constraints are enforced (the dense grid
        for the reported metrics is ``dense_factor`` times finer, and any violation found there
        is added to the optimizer's samples and solved again).
    quadrature : int
        Gauss-Legendre nodes of the cost integral.
    zero_dynamics : str
        "bound": |tau_v| <= limits.tau_v at the samples; "collocation": tau_v = 0 at
        ``collocation_points`` Gauss-Legendre points (the paper's equality); "exact": virtual
        constraints in a phase variable with the zero dynamics integrated, tau_v = 0 along the
        whole step (:mod:`rabbit_pin.formulations.phase`; ``degree`` is then the Bezier
        degree in the phase).
    collocation_points : int
    dense_factor : int
    periodic : bool
        The step repeats through the impact: dq(0) = impact(q(T), dq(T)).dq, with the impulse
        into the tread and inside the friction cone and the old stance foot lifting off (see
        :mod:`rabbit_pin.transition`). Needs q_start = relabel(q_end).
    push : float [rad/s]
        Push margin of the exact zero dynamics (0: none): the stance contact (friction cone,
        ``limits.normal_force``) and the forward motion must also hold along the zero dynamics
        after a push of +push and of -push on dq1 at lift-off (the stance tibia's rate, like
        ``rabbit-pin simulate --perturb``); :mod:`rabbit_pin.formulations.phase`. Saved only
        when nonzero.
    """

    stairs: Stairs = field(default_factory=Stairs)
    duration: float = 0.5
    degree: int = 4
    q_start: tuple[float, ...] = TABLE2_START
    q_end: tuple[float, ...] = TABLE2_END
    limits: Limits = field(default_factory=Limits)
    stance: str = "left"
    samples: int = 41
    quadrature: int = 16
    zero_dynamics: str = "bound"
    collocation_points: int = 5
    dense_factor: int = 10
    periodic: bool = False
    push: float = 0.0

    def __post_init__(self) -> None:
        instance("stairs", self.stairs, Stairs, "a rabbit_pin.Stairs")
        instance("limits", self.limits, Limits, "a rabbit_pin.Limits")
        finite("duration", self.duration)
        if self.duration <= 0.0:
            raise InvalidArgumentError(f"duration={self.duration} s; expected T > 0")
        if self.duration > MAX_DURATION:
            raise InvalidArgumentError(
                f"duration={self.duration:g} s; expected at most {MAX_DURATION:g} s (one step of "
                "single support)"
            )
        integer("degree", self.degree, 2, MAX_DEGREE, "higher degrees lose digits in the basis")
        for name in ("q_start", "q_end"):
            value = reals(name, getattr(self, name), 5, "5 finite angles in rad")
            object.__setattr__(self, name, value)
        check_stance(self.stance)
        flag("periodic", self.periodic)
        if not isinstance(self.zero_dynamics, str) or self.zero_dynamics not in ZERO_DYNAMICS_MODES:
            raise InvalidArgumentError(
                f"zero_dynamics={self.zero_dynamics!r}; expected one of {ZERO_DYNAMICS_MODES}"
            )
        finite("push", self.push)
        if self.push < 0.0 or (self.push > 0.0 and self.zero_dynamics != "exact"):
            raise InvalidArgumentError(
                f"push={self.push} rad/s; expected a push margin >= 0, and > 0 only with the "
                f"exact zero dynamics (zero_dynamics={self.zero_dynamics!r})"
            )
        integer("samples", self.samples, 3, MAX_SAMPLES, "each sample carries every path row")
        integer("quadrature", self.quadrature, 2, MAX_QUADRATURE)
        integer("dense_factor", self.dense_factor, 1, MAX_DENSE_POINTS)
        dense = (self.samples - 1) * self.dense_factor + 1
        if dense > MAX_DENSE_POINTS:
            raise InvalidArgumentError(
                f"dense_factor={self.dense_factor} with samples={self.samples} makes a dense grid "
                f"of {dense} points; expected at most {MAX_DENSE_POINTS} (each point holds every "
                "path row of the check, about 8 kB: 80,000 points took 0.8 GB a worker)"
            )
        if self.zero_dynamics == "collocation":
            free = 5 * (self.degree - 1)
            why = f"fewer than the {free} free coefficients of degree {self.degree}"
            integer("collocation_points", self.collocation_points, 1, free - 1, why)

    def with_(self, **changes) -> ClimbProblem:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        d = asdict(self)
        if self.push == 0.0:  # files without a push margin read as before (and the golden ones)
            del d["push"]
        d["limits"]["knee"] = None if self.limits.knee is None else list(self.limits.knee)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ClimbProblem:
        d = dict(d)
        d["stairs"] = Stairs(**d["stairs"])
        lim = dict(d["limits"])
        if lim.get("knee") is not None:
            lim["knee"] = tuple(lim["knee"])
        d["limits"] = Limits(**lim)
        d["q_start"], d["q_end"] = tuple(d["q_start"]), tuple(d["q_end"])
        return cls(**d)

    def check_boundary(self, robot: Biped, tol: float = 2e-3) -> None:
        """The boundary configurations put the swing foot where the stairs say, and no body
        segment inside the stairs (stairs too steep or too narrow for the robot to stand on).

        Raises
        ------
        InvalidArgumentError
            Naming the posture, the foot position or the segment and its depth.
        """
        from .body import body_clearance

        for name, q, target in (
            ("q_start", self.q_start, self.stairs.start_foot),
            ("q_end", self.q_end, self.stairs.end_foot),
        ):
            foot = robot.points(np.array(q), self.stance)["swing_foot"]
            if np.linalg.norm(foot - target) > tol:
                raise InvalidArgumentError(
                    f"{name}={q} puts the swing foot at ({foot[0]:.4f}, {foot[1]:.4f}) m; the "
                    f"stairs (tread {self.stairs.tread}, rise {self.stairs.rise}) need "
                    f"({target[0]:.4f}, {target[1]:.4f}) m (tolerance {tol} m)"
                )
        for name, q in (("lift-off (q_start)", self.q_start), ("touch-down (q_end)", self.q_end)):
            depth = {k: float(v[0]) for k, v in body_clearance(robot, self, np.array([q])).items()}
            worst = min(depth, key=depth.get)
            if depth[worst] < -tol:
                raise InvalidArgumentError(
                    f"stairs with tread {self.stairs.tread} m and rise {self.stairs.rise} m "
                    f"cannot be stood on: at {name} the {worst} is {-depth[worst]:.3f} m inside "
                    f"the stairs; expected every body segment outside them (tolerance {tol} m)"
                )


#: Table 2's hip, 0.2439 m behind the stance foot at lift-off, as a fraction of the 0.4 m tread.
TABLE2_HIP_BACK = 0.6097


def default_hip_back(rise: float) -> float:
    """Hip behind the stance foot at lift-off, as a fraction of the tread: Table 2's 0.61 for
    a climb, 0.5 (midway between the feet) on level ground and going down."""
    return TABLE2_HIP_BACK if rise > 0.0 else 0.5


def _leg_angles(
    foot: np.ndarray, hip: np.ndarray, tibia: float, femur: float, bend: float = 1.0
) -> tuple:
    """Tibia (foot -> knee) and femur (knee -> hip) angles of a leg, knee bent forward
    (``bend=1``, q2, q5 >= 0) or backward (``bend=-1``)."""
    d = float(np.linalg.norm(hip - foot))
    beta = math.atan2(*(hip - foot))
    gamma = math.acos(np.clip((tibia**2 + d**2 - femur**2) / (2.0 * tibia * d), -1.0, 1.0))
    phi_t = beta + bend * gamma
    knee = foot + tibia * np.array([math.sin(phi_t), math.cos(phi_t)])
    return phi_t, math.atan2(*(hip - knee))


def boundary_configurations(
    robot: Biped,
    stairs: Stairs,
    torso_lean: float = 0.1745,
    hip_back: float | None = None,
    knee_bend: float = 0.0,
    stance: str = "left",
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """A consistent initial/final pair for given stairs.

    At lift-off the stance (leading) foot is in the middle of its tread at the origin and the
    trailing foot in the middle of the tread behind, (-w, -h). The hip is ``hip_back * w``
    behind the stance foot, as high as the more stretched leg allows with its knee bent by
    ``knee_bend`` (0: straight; a negative bend is refused, it would give the posture of the
    positive one); the other leg reaches it with its knee bent forward (backward
    if ``robot.knee_direction`` is -1, from the robot spec's ``knee = "backward"``). The torso
    leans forward by ``torso_lean`` (absolute, from vertical). The final configuration is the
    initial one relabeled, so the step repeats on alternating legs. With the defaults
    (``hip_back`` from :func:`default_hip_back`) a 20 x 40 cm climb gives the paper's Table 2 to
    1e-4 rad: its trailing leg is the straight one.

    Raises
    ------
    InvalidArgumentError
        If the legs cannot reach the treads.
    """
    check_stance(stance)
    hip_back = default_hip_back(stairs.rise) if hip_back is None else hip_back
    for name, v in (("torso_lean", torso_lean), ("hip_back", hip_back), ("knee_bend", knee_bend)):
        finite(name, v)
    if not 0.0 <= knee_bend < math.pi:
        # the reach depends on cos(knee_bend): -b would silently give the posture of +b
        raise InvalidArgumentError(
            f"knee_bend={knee_bend} rad; expected 0 <= knee_bend < pi (how far the more "
            "stretched leg's knee is bent; the direction of the bend comes from the robot, "
            "knee = 'backward' in its spec)"
        )
    st, sw = robot.legs[stance], robot.legs[other_leg(stance)]
    feet = {"stance": (np.zeros(2), st), "trailing": (stairs.start_foot, sw)}
    x_hip = -hip_back * stairs.tread
    heights = {}
    for name, (foot, leg) in feet.items():
        lt, lf = leg.tibia_length, leg.femur_length
        reach = math.sqrt(lt**2 + lf**2 + 2.0 * lt * lf * math.cos(knee_bend))
        dx = x_hip - foot[0]
        if abs(dx) >= reach:
            raise InvalidArgumentError(
                f"stairs with tread {stairs.tread:g} m and rise {stairs.rise:g} m are out of "
                f"reach: the hip, {abs(dx):.4g} m from the {name} foot horizontally, is beyond "
                f"that leg's {reach:.3f} m (hip_back {hip_back:g}, knee_bend {knee_bend:g} rad)"
            )
        heights[name] = foot[1] + math.sqrt(reach**2 - dx**2)
    hip = np.array([x_hip, min(heights.values())])
    for name, (foot, leg) in feet.items():
        length = leg.tibia_length + leg.femur_length
        if hip[1] - foot[1] < 0.5 * length:
            raise InvalidArgumentError(
                f"stairs with tread {stairs.tread:g} m and rise {stairs.rise:g} m are out of "
                f"reach: the hip would be {hip[1] - foot[1]:.4g} m above the {name} foot; "
                f"expected at least half the leg length ({0.5 * length:.3f} m)"
            )
    knee = float(getattr(robot, "knee_direction", 1.0))  # -1: knees bend backward (Bolt)
    phi1, phi2 = _leg_angles(feet["stance"][0], hip, st.tibia_length, st.femur_length, knee)
    phi5, phi4 = _leg_angles(feet["trailing"][0], hip, sw.tibia_length, sw.femur_length, knee)
    phi3 = torso_lean
    q = np.array([phi1, phi1 - phi2, phi2 - phi3, phi3 - phi4, phi5 - phi4])
    # The URDF may put the paper angles at an offset from its joints: go through the robot's map.
    q_end = robot.relabel(q, other_leg(stance))
    return tuple(float(v) for v in q), tuple(float(v) for v in q_end)


#: The stairs of the paper's Table 2 (tread, rise) [m].
TABLE2_STAIRS = (0.4, 0.2)


def stair_problem(
    robot: Biped,
    rise: float = 0.2,
    tread: float = 0.4,
    torso_lean: float | None = None,
    hip_back: float | None = None,
    knee_bend: float | None = None,
    periodic: bool | None = None,
    **kwargs,
) -> ClimbProblem:
    """A problem for any stairs (descent: rise < 0) with consistent boundary configurations.

    The boundary configurations come from :func:`boundary_configurations` (posture defaults:
    torso lean 0.1745 rad, :func:`default_hip_back`, straight knee); for RABBIT on the paper's
    20 x 40 cm stairs with no posture given they are the paper's Table 2 values, which the
    computed ones match to 1e-4 rad, so every entry point solves the paper's climb for those
    stairs. ``periodic`` defaults to True for the exact zero dynamics (virtual constraints are
    designed for a repeating gait) and False otherwise. Other keyword arguments are
    :class:`ClimbProblem` fields.

    Raises
    ------
    InvalidArgumentError
        If the legs cannot reach the treads, or a boundary posture puts a body segment inside
        the stairs (:meth:`ClimbProblem.check_boundary`); solve refuses what no motion can
        satisfy (:mod:`rabbit_pin.feasibility`).
    TypeError
        ``robot`` is not a :class:`Biped`, or a keyword is not a :class:`ClimbProblem` field.
    """
    _check_robot(robot)
    fixed = ("stairs", "q_start", "q_end", "periodic")
    allowed = [f.name for f in fields(ClimbProblem) if f.name not in fixed]
    unknown = sorted(set(kwargs) - set(allowed))
    if unknown:
        raise TypeError(
            f"stair_problem() got unexpected keyword arguments {unknown}; expected rise, tread, "
            f"torso_lean, hip_back, knee_bend, periodic or ClimbProblem fields {allowed}"
        )
    if periodic is not None:
        flag("periodic", periodic)
    posture = {"torso_lean": torso_lean, "hip_back": hip_back, "knee_bend": knee_bend}
    for name in (k for k, v in posture.items() if v is not None):
        finite(name, posture[name])
    stairs = Stairs(tread=tread, rise=rise)
    stance = kwargs.get("stance", "left")
    if periodic is None:
        periodic = kwargs.get("zero_dynamics") == "exact"
    paper = (tread, rise) == TABLE2_STAIRS and robot.name == "rabbit" and stance == "left"
    if paper and all(v is None for v in posture.values()):
        q0, q1 = TABLE2_START, TABLE2_END
    else:
        q0, q1 = boundary_configurations(
            robot,
            stairs,
            0.1745 if torso_lean is None else torso_lean,
            hip_back,
            0.0 if knee_bend is None else knee_bend,
            stance,
        )
    problem = ClimbProblem(stairs=stairs, q_start=q0, q_end=q1, periodic=periodic, **kwargs)
    problem.check_boundary(robot)  # stairs the robot cannot stand on are refused here
    return problem
