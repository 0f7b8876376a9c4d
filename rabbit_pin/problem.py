"""The stair-climbing optimal control problem: stairs, timing, limits, boundary configurations.

Problems are frozen dataclasses that hold numbers only; :mod:`rabbit_pin.formulations`
turn one into cost and constraint functions for a given robot, and
:func:`~rabbit_pin.solver.solve` runs the optimizer.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from .arguments import finite, flag, instance, integer, reals
from .energy import COST_SMOOTHING, check_cost
from .errors import InvalidArgumentError, RobotSpecError
from .model import Biped, check_stance
from .stairs import Stairs

#: The paper's Table 2 (stance leg = the leading leg, on the middle tread), rad.
TABLE2_START = (0.2618, 1.3140, -1.2267, -0.0219, 0.0)
TABLE2_END = (0.1964, 0.0, 0.0219, 1.2267, 1.3140)
ZERO_DYNAMICS_MODES = ("bound", "collocation", "exact")
#: ClimbProblem.foot_margin's default [m]: each foot 5 cm from its tread's nosing and riser.
FOOT_MARGIN = 0.05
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
    torso : (float, float) or None [rad]
        Range of the torso's absolute angle from vertical, phi3 = q1 - q2 - q3 (positive: leaning
        forward), along the whole step; None (default, as in the paper): no torso limit.
    """

    torque: float = 150.0
    speed: float = 10.0
    mu: float = 0.69
    normal_force: float = 10.0
    tau_v: float = 1.0
    clearance: float = 0.02
    clearance_ramp: float = 0.1
    knee: tuple[float, float] | None = None
    torso: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name not in RANGE_LIMITS:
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
        for name in RANGE_LIMITS:
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _range(f"limits.{name}", value))


#: The :class:`Limits` that are ranges (lower, upper) or None.
RANGE_LIMITS = ("knee", "torso")


def _range(name: str, value) -> tuple[float, float]:
    """``value`` as a (lower, upper) pair of finite floats with lower < upper."""
    lo, hi = reals(name, value, 2, "None or a range (lower, upper) of two finite numbers")
    if not lo < hi:
        raise InvalidArgumentError(f"{name}={value!r}; expected lower < upper")
    return float(lo), float(hi)


def limits_for(robot: Biped, **overrides) -> Limits:
    """Limits for ``robot``: torque and speed from its URDF, the rest from its spec.

    ``torque`` is the smallest ``<limit effort>`` and ``speed`` the smallest ``<limit
    velocity>`` of its four hips and knees (RABBIT: 150 N m and 10 rad/s, all equal; the speed
    bound applies to all five paper rates, as in the paper). The joint ranges are always taken
    from the URDF by the transcription. Other fields come from the robot spec's ``[limits]``
    (``robot.limit_defaults``), then ``overrides`` (None values are ignored).
    """
    check_robot(robot)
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


def check_robot(robot) -> None:
    """Refuse (TypeError) what is not a :class:`Biped`."""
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
    free_posture : bool
        The boundary postures are decision variables (:mod:`rabbit_pin.formulations.ends`):
        q(0) free (``q_start`` is its start value) and, for a periodic step, q(T) =
        relabel(q(0)) with the swing foot at (tread, rise); otherwise q(T) free too, with the
        swing foot anywhere on its tread. Where the stance foot stands on its tread
        (``stairs.foot_offset``) is free as well, within ``foot_margin``. The solved problem
        (``Solution.problem``) holds the optimum's postures and offset.
    free_duration : (float, float) or None [s]
        T is a decision variable within these bounds (``duration``, clipped into them, is its
        start value; the solved problem holds the optimum's T).
    foot_margin : float [m]
        With ``free_posture``: how far each foot stays from its tread's nosing and from the
        riser behind it (a point foot on the edge would need the whole tread's friction at
        the edge). ``tread / 2`` keeps the feet in the middle of their treads.
    cost : str
        What is minimized (:data:`~rabbit_pin.energy.COSTS`): "torque" (the paper's J = int sum
        u^2 dt), "work" (the motors' absolute mechanical work), "electrical" (the motor model's
        electrical energy; needs the robot spec's ``[motors]``) or "cot" (absolute work / (m g
        d), d the hip's advance); :mod:`rabbit_pin.energy`. Saved only when not "torque".
    cost_smoothing : float
        The energy costs' smoothing of their kinks at the end of the continuation, a fraction
        of the robot's power unit (:mod:`rabbit_pin.energy`). Saved only when not the default.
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
    free_posture: bool = False
    free_duration: tuple[float, float] | None = None
    foot_margin: float = FOOT_MARGIN
    cost: str = "torque"
    cost_smoothing: float = COST_SMOOTHING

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
        self._check_free()
        check_cost(self.cost, self.cost_smoothing)

    def _check_free(self) -> None:
        flag("free_posture", self.free_posture)
        if self.free_duration is not None:
            lo, hi = _range("free_duration", self.free_duration)
            if lo <= 0.0:
                raise InvalidArgumentError(
                    f"free_duration={self.free_duration!r} s; expected 0 < lower < upper"
                )
            # duration stays as given: the optimizer starts from it clipped into the range, and
            # a solved problem records its T even outside (its verdict's "duration" row)
            object.__setattr__(self, "free_duration", (lo, hi))
        finite("foot_margin", self.foot_margin)
        half = 0.5 * self.stairs.tread
        if self.free_posture and not 0.0 <= self.foot_margin <= half:
            raise InvalidArgumentError(
                f"foot_margin={self.foot_margin} m; expected 0 <= margin <= tread / 2 = {half:g}"
            )
        # on its tread; foot_margin is the optimizer's bound, which an iterate (the problem as
        # solved by a failed run) may leave: the verdict's "foot_offset" row reports that
        if self.free and abs(self.stairs.foot_offset) > half + 1e-9:
            raise InvalidArgumentError(
                f"stairs.foot_offset={self.stairs.foot_offset} m puts the feet off their treads; "
                f"expected |offset| <= tread / 2 = {half:g} m"
            )

    def end_violations(self) -> dict[str, float]:
        """The free ends' bounds as the verdict's rows: the foot offset beyond
        ``tread / 2 - foot_margin`` [m] (a free posture), T outside ``free_duration`` [s]."""
        out = {}
        if self.free_posture:
            half = 0.5 * self.stairs.tread - self.foot_margin
            out["foot_offset"] = max(0.0, abs(self.stairs.foot_offset) - half)
        if self.free_duration is not None:
            lo, hi = self.free_duration
            out["duration"] = max(0.0, lo - self.duration, self.duration - hi)
        return out

    @property
    def free(self) -> bool:
        """Whether the posture or the duration is a decision variable."""
        return self.free_posture or self.free_duration is not None

    def with_(self, **changes) -> ClimbProblem:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        d = asdict(self)
        # files without the newer options read as before (and the golden ones)
        for key, default in OPTIONAL_FIELDS.items():
            if d[key] == default:
                del d[key]
        if self.stairs.foot_offset == 0.0:
            del d["stairs"]["foot_offset"]
        if self.free_duration is not None:
            d["free_duration"] = list(self.free_duration)
        for name in RANGE_LIMITS:
            value = getattr(self.limits, name)
            d["limits"][name] = None if value is None else list(value)
        if self.limits.torso is None:
            del d["limits"]["torso"]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> ClimbProblem:
        d = dict(d)
        d["stairs"] = Stairs(**d["stairs"])
        lim = dict(d["limits"])
        for name in RANGE_LIMITS:
            if lim.get(name) is not None:
                lim[name] = tuple(lim[name])
        d["limits"] = Limits(**lim)
        if d.get("free_duration") is not None:
            d["free_duration"] = tuple(d["free_duration"])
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
            # a free posture of a step that does not repeat puts the foot anywhere on its tread
            slack = self.free_posture and not self.periodic
            half = 0.5 * self.stairs.tread - self.foot_margin if slack else 0.0
            if slack:  # its tread's middle, seen from the stance foot
                target = target - np.array([self.stairs.foot_offset, 0.0])
            off = np.array([max(abs(foot[0] - target[0]) - half, 0.0), foot[1] - target[1]])
            if np.linalg.norm(off) > tol:
                where = f"within {half:g} m of " if slack else ""
                raise InvalidArgumentError(
                    f"{name}={q} puts the swing foot at ({foot[0]:.4f}, {foot[1]:.4f}) m; the "
                    f"stairs (tread {self.stairs.tread}, rise {self.stairs.rise}) need "
                    f"{where}({target[0]:.4f}, {target[1]:.4f}) m (tolerance {tol} m)"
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


#: Fields saved in solution.json only when they differ from these defaults.
OPTIONAL_FIELDS = {
    "push": 0.0,
    "free_posture": False,
    "free_duration": None,
    "foot_margin": FOOT_MARGIN,
    "cost": "torque",
    "cost_smoothing": COST_SMOOTHING,
}
