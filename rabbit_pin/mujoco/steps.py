"""One step in MuJoCo: its report (:class:`MujocoStepReport`), the measurements that fill it
physics step by physics step (:class:`StepMonitor`), and the per-step table
(:func:`step_table`)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from rabbit_pin.simulate import ARM_FRACTION, MAX_STEP_FACTOR

#: After a touch-down, contact forces within this window are the impact's [s].
IMPACT_WINDOW = 0.010
#: The stance contact is lost (flight) when its force stays 0 this long [s].
FLIGHT_TIME = 0.003
#: The stance foot slipped when it slid more than this after the impact window [m].
SLIP_DISTANCE = 0.005
#: Stance forces are averaged over this many physics steps (5 ms) for the friction needed and
#: min F_z: a loaded soft contact chatters (its force is 0 at about 15 % of the Euler steps, in
#: runs of at most ~1 ms, the foot moving by ~1e-7 m), whatever solref/solimp.
FORCE_WINDOW = 25
#: Samples written for the viewer, every this many physics steps.
SAMPLE_EVERY = 25


@dataclass
class MujocoStepReport:
    """One step in MuJoCo (see :mod:`rabbit_pin.mujoco`)."""

    step: int
    stance: str
    touchdown: bool = False
    ending: str = "no-touchdown"
    start_time: float = float("nan")
    duration: float = float("nan")
    end_time: float = float("nan")
    end_state: list = field(default_factory=list)
    #: world (x, z) of the landing foot's centre, and relative to the middle of tread k + 1
    touchdown_position: list = field(default_factory=lambda: [float("nan")] * 2)
    landing_offset: list = field(default_factory=lambda: [float("nan")] * 2)
    landing_geom: str = ""
    max_tracking_error: float = float("nan")
    max_torque: float = float("nan")
    saturated_fraction: float = float("nan")
    max_friction: float = float("nan")
    min_fz: float = float("nan")
    impact_friction: float = float("nan")
    #: slide of the stance contact point (rolling removed) during the impact window, after it
    impact_slide: float = 0.0
    stance_slide: float = float("nan")
    stance_sink: float = float("nan")
    min_clearance: float = float("nan")
    scuffs: int = 0

    @property
    def ok(self) -> bool:
        return self.ending == "touchdown" and self.scuffs == 0


class StepMonitor:
    """The measurements of one step, fed once per physics step, then its report.

    ``anchor`` is the stance foot's centre at the start, ``dt`` the physics step, ``radius``
    the foot sphere's, ``T`` the nominal step duration. ``t`` is the time into the step and
    ``ending`` None until the step ends (see :mod:`rabbit_pin.mujoco`).
    """

    def __init__(self, rep: MujocoStepReport, anchor, dt: float, radius: float, T: float):
        self.rep, self.anchor = rep, anchor
        self.dt, self.radius, self.T = dt, radius, T
        self.t, self.n, self.ending = 0.0, 0, None
        self.ts, self.qs, self.errs, self.taus, self.sat = [], [], [], [], 0
        self.fz_min, self.fric, self.imp = np.inf, 0.0, np.zeros(2)
        self.slide, self.sink, self.lost, self.settled = 0.0, 0.0, 0.0, anchor[0]
        self.phi0 = None
        self.swing_free, self.clears = False, []
        self.window, self.acc = deque(), np.zeros(2)

    def control(self, t_world: float, q, err: float, tau, raw, limit: float) -> None:
        """A control step: the sample for the viewer, tracking error, torque, saturation."""
        if self.n % SAMPLE_EVERY == 0:
            self.ts.append(t_world + self.t)
            self.qs.append(q.tolist())
        self.errs.append(err)
        self.taus.append(np.abs(tau).max())
        self.sat += bool(np.abs(raw).max() > limit * (1.0 + 1e-3))

    def stance_contact(self, q, foot, F, averaged: bool) -> None:
        """The stance foot's centre ``foot`` and contact force ``F``: impact impulse and slide
        in the impact window; after it slide, lost contact and the (windowed, ``averaged``
        when the swing foot is free) friction needed and min F_z; sinking throughout."""
        if self.phi0 is None:
            self.phi0 = q[0]
        # slide of the contact point: the centre's motion minus the sphere's rolling
        rolled = foot[0] - self.radius * (q[0] - self.phi0)
        self.sink = max(self.sink, self.anchor[1] - foot[1])
        if self.t < IMPACT_WINDOW:
            self.imp += F * self.dt
            self.settled = rolled
            self.rep.impact_slide = float(abs(rolled - self.anchor[0]))
            return
        self.slide = max(self.slide, abs(rolled - self.settled))
        self.lost = self.lost + self.dt if F[1] <= 0.0 else 0.0
        self.acc += F
        if len(self.window) == FORCE_WINDOW:
            self.acc -= self.window.popleft()
        self.window.append(F.copy())
        if len(self.window) == FORCE_WINDOW and averaged:
            Fa = self.acc / FORCE_WINDOW
            self.fz_min = min(self.fz_min, Fa[1])
            if Fa[1] > 1.0:
                self.fric = max(self.fric, abs(Fa[0]) / Fa[1])

    def swing_contact(self, n_contacts: int, geoms: list[str]) -> None:
        """The swing foot's contacts: a touch-down once armed, a scuff before."""
        if n_contacts == 0:
            self.swing_free = True
        elif self.t >= ARM_FRACTION * self.T:
            self.ending = "touchdown"
            self.rep.landing_geom = geoms[0]
        elif self.swing_free:
            self.rep.scuffs += 1  # the swing foot struck the stairs before it was armed
            self.swing_free = False

    def clearance(self, robot, stairs, q, stance: str, k: int) -> None:
        """The swing leg's clearance over ``stairs`` at a sample, after 10 % of the step."""
        if self.t > 0.1 * self.T and self.n % SAMPLE_EVERY == 0:
            pts = robot.points(q, stance)
            shift = self.anchor - np.array([k * stairs.tread, k * stairs.rise])
            a, b = pts["swing_foot"] + shift, pts["swing_knee"] + shift
            self.clears.append((self.t, float(stairs.segment_clearance(a, b))))

    def advance(self) -> None:
        """One physics step on; the step ends in flight, slip or no touch-down."""
        self.t += self.dt
        self.n += 1
        if self.ending is None:
            if self.lost >= FLIGHT_TIME:
                self.ending = "flight"
            elif max(self.slide, self.rep.impact_slide) > SLIP_DISTANCE:
                self.ending = "slip"  # (while landing, the impact's impulse left the cone)
            elif self.t > MAX_STEP_FACTOR * self.T:
                self.ending = "no-touchdown"

    def finish(self, t_world: float, state, q, landed, tread_mid) -> tuple[MujocoStepReport, dict]:
        """The report and the viewer's samples of the ended step; ``state`` is the final
        (qpos, qvel), ``q`` its paper coordinates, ``landed`` the swing foot's centre."""
        rep, t = self.rep, self.t
        rep.ending, rep.touchdown = self.ending, self.ending == "touchdown"
        rep.end_time = t_world + t
        rep.duration = t
        rep.end_state = [float(v) for v in np.concatenate(state)]
        self.ts.append(t_world + t)
        self.qs.append(q.tolist())
        rep.max_tracking_error = float(max(self.errs))
        rep.max_torque = float(max(self.taus))
        rep.saturated_fraction = self.sat / max(len(self.taus), 1)
        rep.max_friction = float(self.fric)
        rep.min_fz = float(self.fz_min) if np.isfinite(self.fz_min) else float("nan")
        imp = self.imp
        rep.impact_friction = float(abs(imp[0]) / imp[1]) if imp[1] > 0 else float("inf")
        rep.stance_slide = float(self.slide)
        rep.stance_sink = float(self.sink)
        inner = [c for tc, c in self.clears if tc < t - 0.02 * self.T]  # as in Simulator
        clear_min = min(inner) if inner else float("nan")
        rep.min_clearance = float(clear_min)
        if clear_min < -1e-3:
            rep.scuffs += 1
        if rep.touchdown:
            rep.touchdown_position = [float(landed[0]), float(landed[1])]
            rep.landing_offset = [float(landed[0] - tread_mid[0]), float(landed[1] - tread_mid[1])]
        sample = {"t": self.ts, "q": self.qs, "stance": rep.stance, "foot": self.anchor.tolist()}
        return rep, sample


def step_table(reports) -> str:
    """The per-step table of a MuJoCo run."""
    head = (
        f"{'step':>4} {'ok':>3} {'ending':>12} {'T [s]':>7} {'land dx,dz [mm]':>16} "
        f"{'mu req':>7} {'min Fz':>7} {'imp mu':>7} {'skid mm':>7} {'slide mm':>8} {'sink mm':>7} "
        f"{'clear':>7} {'scuff':>5} {'sat %':>6}"
    )
    lines = [head]
    for r in reports:
        dx, dz = (1e3 * np.array(r.landing_offset)).tolist()
        lines.append(
            f"{r.step:>4} {'yes' if r.ok else 'no':>3} {r.ending:>12} {r.duration:7.4f} "
            f"{dx:7.1f},{dz:7.1f}  {r.max_friction:7.3f} {r.min_fz:7.1f} "
            f"{r.impact_friction:7.3f} {1e3 * r.impact_slide:7.2f} {1e3 * r.stance_slide:8.2f} "
            f"{1e3 * r.stance_sink:7.2f} "
            f"{r.min_clearance:7.4f} {r.scuffs:>5} {100 * r.saturated_fraction:6.1f}"
        )
    return "\n".join(lines)
