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
(:func:`rabbit_pin.dynamics.impact`) and the relabeling give the next step's state. Each step
is checked for slipping (required friction above mu, or F_z <= 0), scuffing (the swing tibia
inside the stairs before touch-down, or any other body segment inside the flight at any time),
and a valid impact.

The Poincare return map P takes the post-impact state of one step to that of the next; its
linearization is taken by central differences about the fixed point reached by iterating P.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from .errors import InvalidArgumentError, SolutionFileError
from .limits import body_clearance
from .model.dynamics import mass_matrix
from .trajectory import basis

#: Closed-loop bandwidth of the output dynamics [rad/s] (critically damped).
DEFAULT_OMEGA = 20.0
RTOL, ATOL = 1e-8, 1e-8
#: Touch-down is looked for only after this fraction of the nominal step (lift-off clearance).
ARM_FRACTION = 0.5
#: The integration of a step stops at this multiple of the nominal duration (a fall).
MAX_STEP_FACTOR = 3.0


class Reference:
    """Desired actuated coordinates of a solution, as outputs y = q_a - desired."""

    def __init__(self, sol) -> None:
        self.T = float(sol.problem.duration)
        self.phase = sol.phase
        self.coefficients = np.asarray(sol.coefficients, dtype=float)
        self.degree = self.coefficients.shape[1] - 1
        if self.phase is not None:
            self.c = self.phase.c
            self.theta_plus = self.phase.theta_plus
            self.span = self.phase.theta_minus - self.theta_plus

    @property
    def kind(self) -> str:
        return "virtual constraints h(theta)" if self.phase is not None else "time q_a*(t)"

    def outputs(self, t: float, q: np.ndarray, dq: np.ndarray):
        """y, dy, L (4, 5) and extra (4,) with  d2y/dt2 = L ddq + extra."""
        S = np.eye(5)[1:]
        if self.phase is None:
            tau = min(max(t, 0.0), self.T)
            b = basis(self.degree, self.T, np.array([tau]))
            c = self.coefficients[1:].T
            qd, vd, ad = b.b0 @ c, b.b1 @ c, b.b2 @ c
            if t > self.T:  # hold the final posture
                vd, ad = 0.0 * vd, 0.0 * ad
            return q[1:] - qd[0], dq[1:] - vd[0], S, -ad[0]
        theta, rate = float(self.c @ q), float(self.c @ dq)
        b = basis(self.degree, self.span, np.array([theta - self.theta_plus]))
        c = self.coefficients[1:].T
        h, h1, h2 = (b.b0 @ c)[0], (b.b1 @ c)[0], (b.b2 @ c)[0]
        return q[1:] - h, dq[1:] - h1 * rate, S - np.outer(h1, self.c), -h2 * rate**2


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

    @property
    def ok(self) -> bool:
        return self.touchdown and self.valid_impact and not (self.scuffed or self.slipped)

    @property
    def flags(self) -> list[str]:
        """What went wrong (or was notable) in this step, as words."""
        return [
            n
            for n, f in (
                ("no-touchdown", not self.touchdown),
                ("scuff", self.scuffed),
                ("slip", self.slipped),
                ("bad-impact", self.touchdown and not self.valid_impact),
                ("saturated", self.saturated),
            )
            if f
        ]


class Simulator:
    """Closed-loop hybrid simulation of a robot tracking a solution."""

    def __init__(self, robot, sol, omega: float = DEFAULT_OMEGA, torque_limit=None) -> None:
        if not omega > 0:
            raise InvalidArgumentError(f"omega={omega}; expected a positive bandwidth [rad/s]")
        self.robot, self.sol = robot, sol
        self.ref = Reference(sol)
        self.stairs = sol.problem.stairs
        self.mu = sol.problem.limits.mu
        self.limit = sol.problem.limits.torque if torque_limit is None else torque_limit
        self.kp, self.kd = omega**2, 2.0 * omega
        self.control_on = True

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
        M = mass_matrix(self.robot, q[None], stance)[0]
        H = self.robot.inverse_dynamics(q, dq, np.zeros(5), stance)
        return M, np.concatenate(([H.tau_v], H.u))

    def rhs(self, t: float, x: np.ndarray, stance: str) -> np.ndarray:
        q, dq = x[:5], x[5:]
        M, H = self._terms(q, dq, stance)
        u = self.control(t, q, dq, M, H)
        ddq = np.linalg.solve(M, np.concatenate(([0.0], u)) - H)
        return np.concatenate((dq, ddq))

    def swing_height(self, x: np.ndarray, stance: str) -> float:
        """Swing foot height above the next tread (relative to the stance foot) [m]."""
        foot = self.robot.points(x[:5], stance)["swing_foot"]
        return float(foot[1] - self.stairs.rise)

    def step(self, q0, dq0, stance: str, index: int = 0):
        """One step from a post-impact state: samples, report, and the next post-impact state."""
        T = self.ref.T
        x0 = np.concatenate((q0, dq0))
        f = lambda t, x: self.rhs(t, x, stance)  # noqa: E731
        max_step = T / 50.0
        arm = solve_ivp(
            f,
            (0.0, ARM_FRACTION * T),
            x0,
            method="DOP853",
            rtol=RTOL,
            atol=ATOL,
            max_step=max_step,
            dense_output=True,
        )
        event = lambda t, x: self.swing_height(x, stance)  # noqa: E731
        event.terminal, event.direction = True, -1.0
        rest = solve_ivp(
            f,
            (ARM_FRACTION * T, MAX_STEP_FACTOR * T),
            arm.y[:, -1],
            method="DOP853",
            rtol=RTOL,
            atol=ATOL,
            max_step=max_step,
            events=event,
            dense_output=True,
        )
        td = len(rest.t_events[0]) > 0
        t_end = float(rest.t_events[0][0]) if td else float(rest.t[-1])
        ts = np.concatenate(
            (np.linspace(0.0, ARM_FRACTION * T, 60)[:-1], np.linspace(ARM_FRACTION * T, t_end, 80))
        )
        xs = np.vstack([arm.sol(t) if t < ARM_FRACTION * T else rest.sol(t) for t in ts])
        if td:
            xs[-1] = rest.y_events[0][0]
        rep = self._report(index, stance, td, ts, xs)
        nxt = None
        if td:
            imp = self.robot.impact(xs[-1, :5], xs[-1, 5:], stance)
            F = imp.impulse
            rep.impact_normal = float(F[1])
            rep.impact_friction = float(abs(F[0]) / F[1]) if F[1] > 0 else float("inf")
            rep.liftoff_speed = float(imp.liftoff_velocity[1])
            rep.valid_impact = bool(
                F[1] > 0 and abs(F[0]) <= self.mu * F[1] and imp.liftoff_velocity[1] > 0
            )
            nxt = (imp.q, imp.dq, imp.stance)
        return ts, xs, rep, nxt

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
            max_friction=float(np.nanmax(np.abs(fx) / np.where(fz > 0, fz, np.nan))),
            min_fz=float(fz.min()),
            min_clearance=float(clear[inner].min()) if inner.any() else float("nan"),
        )
        body = body_clearance(self.robot, self.sol.problem, q, stance=stance)
        others = min(float(v.min()) for k, v in body.items() if k != "swing tibia")
        rep.min_body_clearance = min(others, rep.min_clearance) if inner.any() else others
        rep.scuffed = bool(inner.any() and clear[inner].min() < -1e-3) or others < -1e-3
        rep.slipped = bool(fz.min() <= 0.0 or rep.max_friction > self.mu)
        if td and abs(foot[0] - self.stairs.tread) > 0.5 * self.stairs.tread:
            rep.scuffed = True  # landed off the next tread
        return rep

    # ------------------------------------------------------------------ many steps
    def run(self, stairs: int = 10, dq_push: np.ndarray | None = None):
        """Climb ``stairs`` steps from the solution's own start (plus ``dq_push``).

        The run goes on through a slip, a scuff or an impact outside the friction cone (each
        is flagged in its step's report; the impact map assumes the foot sticks) and stops
        when a step does not touch down within ``MAX_STEP_FACTOR`` nominal durations."""
        if isinstance(stairs, bool) or not isinstance(stairs, (int, np.integer)) or stairs < 1:
            raise InvalidArgumentError(f"stairs={stairs!r}; expected an integer >= 1")
        q, dq = np.array(self.sol.q[0]), np.array(self.sol.dq[0])
        if dq_push is not None:
            dq_push = np.asarray(dq_push, dtype=float)
            if dq_push.shape != (5,) or not np.all(np.isfinite(dq_push)):
                raise InvalidArgumentError(
                    f"dq_push={dq_push.tolist()}; expected 5 finite rates [rad/s]"
                )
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
            if nxt is None:  # no touch-down: a fall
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


SIMULATION_FORMAT = "rabbit_pin.simulation/1"


def write_simulation(path: str | Path, robot_name: str, reports, samples, extra: dict) -> Path:
    """Write ``simulation.json`` (``path`` may be a directory). ``extra["solution"]``, the
    solution file simulated, is stored relative to the simulation file's folder."""
    from .outputs import check_output_dir, check_output_file
    from .solution import write_atomically

    path = Path(path)
    if path.suffix == ".json" and not path.is_dir():
        check_output_file(path, "simulation.json", (".json",))
    else:
        path = check_output_dir(path, "simulation.json") / "simulation.json"
    extra = dict(extra)
    if "solution" in extra:
        where = Path(extra["solution"]).resolve()
        extra["solution"] = os.path.relpath(where, path.parent.resolve())
    data = {
        "format": SIMULATION_FORMAT,
        "robot": robot_name,
        "steps": [r.__dict__ | {"ok": r.ok} for r in reports],
        "samples": samples,
        **extra,
    }
    return write_atomically(path, json.dumps(data, indent=1, default=float))


def read_simulation(path: str | Path) -> tuple[dict, Path]:
    """A ``simulation.json`` (or the directory holding one) and the solution file it simulated.

    Raises
    ------
    SolutionFileError
        If it is missing, not JSON, or lacks the fields the viewer needs.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "simulation.json"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise SolutionFileError(
            f"{path}: no such file; expected a simulation.json (rabbit-pin simulate DIR)"
        ) from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise SolutionFileError(f"{path}: not a readable simulation ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != SIMULATION_FORMAT:
        raise SolutionFileError(f"{path}: not a rabbit_pin simulation (format {SIMULATION_FORMAT})")
    samples = data.get("samples")
    keys = ("t", "q", "stance", "foot")
    if (
        not isinstance(samples, list)
        or not samples
        or not all(isinstance(s, dict) and all(k in s for k in keys) for s in samples)
    ):
        raise SolutionFileError(
            f"{path}: 'samples' is missing or malformed; expected a list of steps with {keys}"
        )
    if not isinstance(data.get("solution"), str):
        raise SolutionFileError(f"{path}: no 'solution' path; expected the simulated solution")
    return data, (path.parent / data["solution"]).resolve()


__all__ = ["Reference", "Simulator", "StepReport", "read_simulation", "stability"]
