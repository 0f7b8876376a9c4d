"""Closed-loop hybrid simulation of a solved gait up a flight of stairs, and its return map.

Single support: the pinned robot's dynamics M(q) ddq + H(q, dq) = (0, u) (no ankle torque),
integrated with scipy's ``solve_ivp`` (DOP853, tight tolerances, a bounded step so no
touch-down is stepped over). Control: input-output linearization of the outputs

* y = q_a - q_a*(t)        for a time-polynomial solution (the paper's formulation), and
* y = q_a - h(theta(q))    for an exact-zero-dynamics solution (virtual constraints),

q_a = (q2..q5): u solves  L M^-1 (B u - H) + extra = -Kp y - Kd dy  (a model-based
feed-forward plus PD feedback on the actuated coordinates), then is saturated at the torque
limit. Touch-down is the swing foot reaching the next tread's height, an event located by the
integrator's root finder after half the nominal step; the impact map
(:func:`rabbit_pin.model.dynamics.impact`) and the relabeling give the next step's state.

The contact is unilateral: single support holds only while F_z > 0 and |F_x| <= mu F_z. Both
are terminal integrator events (F_z and mu F_z - |F_x| crossing zero, also checked at the
step's first instant), so a step ends in one of (``StepReport.ending``)

* ``"touchdown"``: the swing foot reached the tread with the stance contact held, and the
  impact is admissible (impulse into the tread and inside the cone, old stance foot lifting);
* ``"bad-impact"``: it reached the tread, but the impact is not admissible;
* ``"slip"``: the friction needed exceeded mu first (the foot would slide);
* ``"flight"``: F_z reached 0 first (the foot would lift off: a fall). With a finite mu the
  cone fails first as F_z falls to 0 (unless F_x reaches 0 with it), so an unloading foot
  ends as a slip; ``mu=inf`` (no friction limit) leaves only the flight;
* ``"no-touchdown"``: no touch-down within ``MAX_STEP_FACTOR`` nominal durations,

with its time (``end_time``), state (``end_state``) and contact force (``end_grf``). Only a
touch-down gives a next step: :meth:`Simulator.run` stops at the first step that is not clean
(also a scuff: the swing tibia inside the stairs, any other body segment inside the flight
at any time, or a landing off the next tread).

The Poincare return map P takes the post-impact state of one step to that of the next; its
linearization is taken by central differences about the fixed point reached by iterating P.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from ..arguments import instance, integer, is_real, numbers_of
from ..body import body_clearance
from ..errors import InvalidArgumentError, SimulationError
from ..model.pinned import PinnedStance
from .reference import Reference

#: Closed-loop bandwidth of the output dynamics [rad/s] (critically damped).
DEFAULT_OMEGA = 20.0
RTOL, ATOL = 1e-8, 1e-8
#: Touch-down is looked for only after this fraction of the nominal step (lift-off clearance).
ARM_FRACTION = 0.5
#: The integration of a step stops at this multiple of the nominal duration (a fall).
MAX_STEP_FACTOR = 3.0
#: Bounds of a run. The bandwidth [rad/s]: the closed loop's eigenvalues are -omega, so the
#: explicit integrator's steps shrink as 1/omega (RABBIT's level step: 1,000 right-hand sides
#: at 20 rad/s, 14,000 at 1,000; 1e6 ran 10 minutes for 2 stairs). The right-hand sides of one
#: step, 7 times what 1,000 rad/s needs (beyond, a SimulationError instead of hours). The
#: stairs of a run (each takes seconds). The push on any rate [rad/s], ten times the paper's
#: speed limit (1e300 overflowed the dynamics, and the integrator ran on in NaNs).
MAX_OMEGA, MAX_EVALUATIONS, MAX_STAIRS, MAX_PUSH = 1000.0, 100_000, 1000, 100.0


class _OverBudget(Exception):
    pass


@dataclass
class StepReport:
    step: int
    stance: str
    touchdown: bool
    touchdown_time: float = float("nan")
    touchdown_position: list = field(default_factory=lambda: [float("nan")] * 2)
    max_tracking_error: float = float("nan")
    max_torque: float = float("nan")
    saturated: bool = False
    max_friction: float = float("nan")
    min_fz: float = float("nan")
    min_clearance: float = float("nan")
    min_body_clearance: float = float("nan")
    scuffed: bool = False
    slipped: bool = False
    impact_friction: float = float("nan")
    impact_normal: float = float("nan")
    liftoff_speed: float = float("nan")
    valid_impact: bool = False
    #: "touchdown", "bad-impact", "slip", "flight" or "no-touchdown" (module docstring)
    ending: str = "no-touchdown"
    end_time: float = float("nan")
    #: (q, dq) where the step ended, 10 numbers
    end_state: list = field(default_factory=list)
    end_grf: list = field(default_factory=lambda: [float("nan")] * 2)

    @property
    def ok(self) -> bool:
        return (
            self.ending == "touchdown" and self.valid_impact and not (self.scuffed or self.slipped)
        )

    @property
    def flags(self) -> list[str]:
        """What went wrong (or was notable) in this step, as words."""
        return [
            n
            for n, f in (
                ("no-touchdown", self.ending == "no-touchdown"),
                ("scuff", self.scuffed),
                ("slip", self.ending == "slip" or (self.slipped and self.ending != "flight")),
                ("flight", self.ending == "flight"),
                ("bad-impact", self.ending == "bad-impact"),
                ("saturated", self.saturated),
            )
            if f
        ]


class Simulator:
    """Closed-loop hybrid simulation of a robot tracking a solution."""

    def __init__(
        self, robot, sol, omega: float = DEFAULT_OMEGA, torque_limit=None, mu=None
    ) -> None:
        """``torque_limit``: the controller's saturation [N m]; ``mu``: the friction the
        ground offers (``inf``: no friction limit, only F_z > 0 holds the contact); each
        defaults to the solution's limit (the plan may keep a margin below both).

        Raises
        ------
        RobotMismatchError
            ``robot`` is not the robot ``sol`` was solved for (its recorded fingerprint, or
            its robot name: :meth:`~rabbit_pin.Solution.check_robot`).
        """
        from ..model import Biped
        from ..solution import Solution

        instance("robot", robot, Biped, "a rabbit_pin.Biped")
        instance("sol", sol, Solution, "a rabbit_pin.Solution (Solution.load(DIR))")
        sol.check_robot(robot)
        if not (is_real(omega) and 0 < omega <= MAX_OMEGA):
            raise InvalidArgumentError(
                f"omega={omega!r}; expected a positive bandwidth of at most {MAX_OMEGA:g} rad/s "
                "(the closed loop is as stiff as omega: the integrator's steps shrink as 1/omega)"
            )
        self.robot, self.sol = robot, sol
        self.ref = Reference(sol)
        self.stairs = sol.problem.stairs
        if mu is not None and not (is_real(mu) and mu > 0):
            raise InvalidArgumentError(
                f"mu={mu!r}; expected a friction coefficient > 0 (inf: no friction limit)"
            )
        self.mu = sol.problem.limits.mu if mu is None else float(mu)
        if torque_limit is not None and not (
            is_real(torque_limit) and np.isfinite(torque_limit) and torque_limit > 0
        ):
            raise InvalidArgumentError(
                f"torque_limit={torque_limit!r}; expected a finite controller saturation > 0 [N m]"
            )
        self.limit = sol.problem.limits.torque if torque_limit is None else float(torque_limit)
        self.kp, self.kd = omega**2, 2.0 * omega
        self.control_on = True
        # single-sample dynamics (rabbit_pin.model.pinned): the same M, H and grf as
        # rabbit_pin.model.dynamics, without its per-call overhead
        self._pinned = {s: PinnedStance(robot, s) for s in ("left", "right")}

    # ------------------------------------------------------------------ single support
    def control(self, t: float, q: np.ndarray, dq: np.ndarray, M, H, raw: bool = False):
        """Saturated torques u (and, if ``raw``, the unsaturated ones)."""
        if not self.control_on:
            u = np.zeros(4)
        else:
            y, dy, L, extra = self.ref.outputs(t, q, dq)
            v = -self.kp * y - self.kd * dy
            Minv = np.linalg.inv(M)
            A = L @ Minv[:, 1:]  # B = (0; I4)
            u = np.linalg.solve(A, v - extra + L @ Minv @ H)
        out = np.clip(u, -self.limit, self.limit)
        return (out, u) if raw else out

    def _terms(self, q, dq, stance):
        M, H, _, _ = self._pinned[stance].terms(q, dq)
        return M, H

    def rhs(self, t: float, x: np.ndarray, stance: str) -> np.ndarray:
        q, dq = x[:5], x[5:]
        M, H = self._terms(q, dq, stance)
        u = self.control(t, q, dq, M, H)
        return np.concatenate((dq, self._pinned[stance].accelerations(q, dq, u)))

    def grf(self, t: float, x: np.ndarray, stance: str) -> np.ndarray:
        """(F_x, F_z) the pinned stance foot needs in closed loop at (t, x) [N]."""
        q, dq = x[:5], x[5:]
        M, H = self._terms(q, dq, stance)
        u = self.control(t, q, dq, M, H)
        return self._pinned[stance].forward(q, dq, u)[1]

    def _contact_events(self, stance: str):
        """Terminal events: F_z = 0 (flight) and mu F_z - |F_x| = 0 (slip; never with no
        friction limit)."""

        def flight(t, x):
            return float(self.grf(t, x, stance)[1])

        def slip(t, x):
            if self.mu == np.inf:
                return 1.0
            f = self.grf(t, x, stance)
            return float(self.mu * f[1] - abs(f[0]))

        for e in (flight, slip):
            e.terminal, e.direction = True, -1.0
        return [flight, slip]

    def swing_height(self, x: np.ndarray, stance: str) -> float:
        """Swing foot height above the next tread (relative to the stance foot) [m]."""
        foot = self.robot.points(x[:5], stance)["swing_foot"]
        return float(foot[1] - self.stairs.rise)

    def step(self, q0, dq0, stance: str, index: int = 0):
        """One step from a post-impact state: samples, report, and the next post-impact state:
        the impact map's, None if the swing foot did not touch down with the contact held.
        (After an inadmissible impact, ``report.ending == "bad-impact"``, the state is what a
        sticking impact would give; :meth:`run` stops there.)

        The samples, on which the report's extremes are taken, are evenly spaced in two parts:
        60 from 0 to ``t_arm = ARM_FRACTION * T`` and 80 from there to the end (139 in all:
        they share ``t_arm``). A step whose contact fails before ``t_arm`` has
        ``int(60 t_end / t_arm) + 1`` (at least 2) from 0 to ``t_end``, and one whose contact
        fails at once the one sample at 0. The last sample is the end state."""
        try:
            return self._step(q0, dq0, stance, index)
        except _OverBudget:
            raise SimulationError(
                f"step {index} needed more than {MAX_EVALUATIONS} evaluations of the dynamics, "
                "or its state overflowed (a closed loop too stiff to integrate: bandwidth "
                f"{np.sqrt(self.kp):g} rad/s, torque limit {self.limit:g} N m); expected a lower "
                "omega or a smaller push"
            ) from None

    def _step(self, q0, dq0, stance: str, index: int):
        T = self.ref.T
        x0 = np.concatenate((q0, dq0))
        budget = [MAX_EVALUATIONS]

        def f(t, x):
            budget[0] -= 1
            if budget[0] < 0 or not np.all(np.isfinite(x)):
                raise _OverBudget
            return self.rhs(t, x, stance)

        max_step = T / 50.0
        contact = self._contact_events(stance)
        opts = dict(method="DOP853", rtol=RTOL, atol=ATOL, max_step=max_step, dense_output=True)
        g0 = self.grf(0.0, x0, stance)
        if g0[1] <= 0.0 or abs(g0[0]) > self.mu * g0[1]:  # the contact fails at once
            ts, xs = np.zeros(1), x0[None]
            rep = self._report(index, stance, False, ts, xs)
            ending = "flight" if g0[1] <= 0.0 else "slip"
            self._end(rep, ending, 0.0, x0, g0)
            return ts, xs, rep, None
        t_arm = ARM_FRACTION * T
        arm = solve_ivp(f, (0.0, t_arm), x0, events=contact, **opts)
        ending, t_end, x_end = None, t_arm, arm.y[:, -1]
        for name, te, ye in zip(("flight", "slip"), arm.t_events, arm.y_events, strict=True):
            if len(te) and (ending is None or te[0] < t_end):
                ending, t_end, x_end = name, float(te[0]), ye[0]
        rest = None
        if ending is None:
            event = lambda t, x: self.swing_height(x, stance)  # noqa: E731
            event.terminal, event.direction = True, -1.0
            rest = solve_ivp(
                f, (t_arm, MAX_STEP_FACTOR * T), x_end, events=[event, *contact], **opts
            )
            ending, t_end, x_end = "no-touchdown", float(rest.t[-1]), rest.y[:, -1]
            names = ("touchdown", "flight", "slip")
            for name, te, ye in zip(names, rest.t_events, rest.y_events, strict=True):
                if len(te) and (ending == "no-touchdown" or te[0] < t_end):
                    ending, t_end, x_end = name, float(te[0]), ye[0]
        td = ending == "touchdown"
        n_arm = 60 if rest is not None else max(2, int(60 * t_end / t_arm) + 1)
        ts = np.linspace(0.0, min(t_end, t_arm), n_arm)
        if rest is not None:
            ts = np.concatenate((ts[:-1], np.linspace(t_arm, t_end, 80)))
        xs = np.vstack([arm.sol(t) if t <= t_arm else rest.sol(t) for t in ts])
        xs[-1] = x_end
        rep = self._report(index, stance, td, ts, xs)
        self._end(rep, ending, t_end, x_end, self.grf(t_end, x_end, stance))
        nxt = None
        if td:
            imp = self.robot.impact(xs[-1, :5], xs[-1, 5:], stance)
            F = imp.impulse
            rep.impact_normal = float(F[1])
            rep.impact_friction = float(abs(F[0]) / F[1]) if F[1] > 0 else float("inf")
            rep.liftoff_speed = float(imp.liftoff_velocity[1])
            # inside the cone up to the contact events' tolerance (1e-6 relative, as for the
            # stance foot's slip below): an optimum whose impulse is on the cone's edge, feasible
            # to the planner's tolerance, is not refused for its last digits
            edge = self.mu * F[1] + 1e-6 * max(1.0, abs(float(F[1])))
            rep.valid_impact = bool(F[1] > 0 and abs(F[0]) <= edge and imp.liftoff_velocity[1] > 0)
            nxt = (imp.q, imp.dq, imp.stance)
            if not rep.valid_impact:
                rep.ending = "bad-impact"
        return ts, xs, rep, nxt

    @staticmethod
    def _end(rep: StepReport, ending: str, t: float, x: np.ndarray, grf: np.ndarray) -> None:
        rep.ending, rep.end_time = ending, float(t)
        rep.end_state = [float(v) for v in x]
        rep.end_grf = [float(v) for v in grf]
        if ending in ("slip", "flight"):
            rep.slipped = True

    def _report(self, index, stance, td, ts, xs) -> StepReport:
        q, dq = xs[:, :5], xs[:, 5:]
        us, ys, ddqs, raws = [], [], [], []
        for t, qi, dqi in zip(ts, q, dq, strict=True):
            M, H = self._terms(qi, dqi, stance)
            u, raw = self.control(t, qi, dqi, M, H, raw=True)
            us.append(u)
            raws.append(raw)
            ddqs.append(np.linalg.solve(M, np.concatenate(([0.0], u)) - H))
            ys.append(np.abs(self.ref.outputs(t, qi, dqi)[0]).max())
        u, ddq = np.array(us), np.array(ddqs)
        grf = self.robot.inverse_dynamics(q, dq, ddq, stance).grf
        fx, fz = grf[:, 0], grf[:, 1]
        pts = self.robot.points(q, stance)
        clear = self.stairs.segment_clearance(pts["swing_foot"], pts["swing_knee"])
        inner = (ts > 0.1 * self.ref.T) & (ts < ts[-1] - 0.02 * self.ref.T)
        foot = pts["swing_foot"][-1]
        rep = StepReport(
            step=index,
            stance=stance,
            touchdown=bool(td),
            touchdown_time=float(ts[-1]) if td else float("nan"),
            touchdown_position=[float(foot[0]), float(foot[1])],
            max_tracking_error=float(max(ys)),
            max_torque=float(np.abs(u).max()),
            saturated=bool(np.abs(np.array(raws)).max() > self.limit * (1.0 + 1e-3)),
            max_friction=_max_ratio(fx, fz),
            min_fz=float(fz.min()),
            min_clearance=float(clear[inner].min()) if inner.any() else float("nan"),
        )
        body = body_clearance(self.robot, self.sol.problem, q, stance=stance)
        others = min(float(v.min()) for k, v in body.items() if k != "swing tibia")
        rep.min_body_clearance = min(others, rep.min_clearance) if inner.any() else others
        rep.scuffed = bool(inner.any() and clear[inner].min() < -1e-3) or others < -1e-3
        # the contact events end the step where the contact fails: up to their tolerance
        tol = 1e-6 * max(1.0, float(np.abs(fz).max()))
        cone = self.mu < np.inf and np.any(np.abs(fx) > self.mu * fz + tol)
        rep.slipped = bool(fz.min() < -tol or cone)
        w = self.stairs.tread  # the next tread's middle is at w - foot_offset
        if td and abs(foot[0] + self.stairs.foot_offset - w) > 0.5 * w:
            rep.scuffed = True  # landed off the next tread
        return rep

    # ------------------------------------------------------------------ many steps
    def run(self, stairs: int = 10, dq_push: np.ndarray | None = None, progress=None):
        """Climb ``stairs`` steps from the solution's own start (plus ``dq_push``);
        ``progress(steps done, stairs)`` is called after each step.

        The run stops at the first step that is not clean (``not report.ok``: it ended in a
        slip, a flight, no touch-down or an inadmissible impact, or it scuffed); that step's
        report says how and where (``ending``, ``end_time``, ``end_state``)."""
        integer("stairs", stairs, 1, MAX_STAIRS, "each stair takes seconds")
        if progress is not None and not callable(progress):
            raise TypeError(f"progress={progress!r}; expected a callable(done, stairs) or None")
        q, dq = np.array(self.sol.q[0]), np.array(self.sol.dq[0])
        if dq_push is not None:
            push = numbers_of("dq_push", dq_push, finite=False)
            if push.shape != (5,) or not np.all(np.abs(push) <= MAX_PUSH):
                raise InvalidArgumentError(
                    f"dq_push={dq_push!r}; expected 5 finite rates of at most {MAX_PUSH:g} rad/s"
                )
            dq_push = push
            dq = dq + np.asarray(dq_push, dtype=float)
        stance = self.sol.problem.stance
        reports, samples, states = [], [], [(q.copy(), dq.copy())]
        foot = np.zeros(2)
        t0 = 0.0
        for k in range(stairs):
            ts, xs, rep, nxt = self.step(q, dq, stance, k)
            reports.append(rep)
            samples.append(
                {
                    "t": (ts + t0).tolist(),
                    "q": xs[:, :5].tolist(),
                    "stance": stance,
                    "foot": foot.tolist(),
                }
            )
            if progress is not None:
                progress(k + 1, stairs)
            if nxt is None or not rep.ok:  # the contact failed, or a scuff: stop there
                break
            t0 += ts[-1]
            foot = foot + np.array(rep.touchdown_position)
            q, dq, stance = nxt
            states.append((q.copy(), dq.copy()))
        return reports, samples, states

    def return_map(self, x: np.ndarray, stance: str) -> np.ndarray | None:
        _, _, rep, nxt = self.step(x[:5], x[5:], stance)
        if nxt is None:
            return None
        return np.concatenate((nxt[0], nxt[1]))

    def poincare(self, x_star: np.ndarray, stance: str, eps: float = 1e-5):
        """Central-difference Jacobian of the return map at x_star, and its eigenvalues. The
        map is taken between steps of the same stance label (the relabeled state)."""
        cols = []
        for i in range(10):
            d = np.zeros(10)
            d[i] = eps
            a, b = self.return_map(x_star + d, stance), self.return_map(x_star - d, stance)
            if a is None or b is None:
                raise InvalidArgumentError("a perturbed step did not touch down")
            cols.append((a - b) / (2 * eps))
        J = np.column_stack(cols)
        return J, np.linalg.eigvals(J)


def _max_ratio(fx: np.ndarray, fz: np.ndarray) -> float:
    """max |F_x| / F_z over the samples with F_z > 0 (inf if there is none)."""
    r = np.abs(fx) / np.where(fz > 0, fz, np.nan)
    return float(np.nanmax(r)) if np.isfinite(r).any() else float("inf")


def stability(sim: Simulator, states: list, stance: str) -> dict:
    """The return map's linearization at the last post-impact state of a run.

    ``states`` are the post-impact states of a run (``Simulator.run``), ``stance`` the stance
    leg of the last of them. Returns ``fixed_point_residual`` (|P(x) - x| at that state),
    ``eigenvalues`` ([re, im] pairs), ``max_abs_eigenvalue`` and ``stable`` (every |eigenvalue|
    < 1).
    """
    x_star = np.concatenate(states[-1])
    residual = sim.return_map(x_star, stance)
    fixed = None if residual is None else float(np.abs(residual - x_star).max())
    _, eig = sim.poincare(x_star, stance)
    mag = float(np.abs(eig).max())
    return {
        "fixed_point_residual": fixed,
        "eigenvalues": [[float(e.real), float(e.imag)] for e in eig],
        "max_abs_eigenvalue": mag,
        "stable": mag < 1.0,
    }
