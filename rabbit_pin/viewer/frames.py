"""Motions as Pinocchio configurations over time, for the viewer.

- :func:`chain_steps` repeats one solved single-support step K times up a flight of stairs,
  relabeling the legs at every step (the stance foot of step k is at world
  ``(k * tread, k * rise)``, and each step swaps the stance leg);
- :func:`trajectory_frames` converts any trajectory in paper coordinates, with the stance leg and
  the world position of the stance foot given per sample (e.g. a simulator's output,
  :func:`simulation_frames`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..arguments import instance, numbers_of
from ..errors import InvalidArgumentError
from ..model import STANCES, Biped, check_stance, other_leg
from ..model.coordinates import as_samples
from ..stairs import Stairs

#: Steps a replay chains by default, and at most: each adds about 40 kB to an offline HTML
#: replay (1,000 wrote 40 MB) and its frames to a live one.
DEFAULT_STEPS = 5
MAX_STEPS = 100


def check_steps(steps, name: str = "steps") -> int:
    """A number of steps to replay: an integer in 1 .. :data:`MAX_STEPS`."""
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise InvalidArgumentError(f"{name}={steps!r}; expected an integer >= 1")
    if steps > MAX_STEPS:
        raise InvalidArgumentError(
            f"{name}={steps}; expected at most {MAX_STEPS} (each step adds about 40 kB to an "
            "HTML replay: 1,000 steps wrote 40 MB)"
        )
    return int(steps)


def check_robot(robot) -> Biped:
    return instance("robot", robot, Biped, "a rabbit_pin.Biped (rabbit_pin.load_biped)")


def check_times(t: ArrayLike, n: int | None = None, strict: bool = False) -> np.ndarray:
    times = numbers_of("t", t, finite=False)
    if times.ndim != 1 or times.shape[0] < 1:
        raise InvalidArgumentError(f"t has shape {times.shape}; expected (N,) with N >= 1")
    if n is not None and times.shape[0] != n:
        raise InvalidArgumentError(f"t has {times.shape[0]} samples but q has {n}; expected equal")
    if not np.all(np.isfinite(times)):
        raise InvalidArgumentError("t contains NaN or infinite values")
    dt = np.diff(times)
    if strict and np.any(dt <= 0):
        raise InvalidArgumentError("t is not strictly increasing")
    if np.any(dt < 0):
        raise InvalidArgumentError("t is decreasing somewhere; expected non-decreasing times")
    return times


def step_stances(stance: str, steps: int) -> list[str]:
    """Stance leg of each of ``steps`` consecutive steps, starting with ``stance``."""
    check_stance(stance)
    return [stance if k % 2 == 0 else other_leg(stance) for k in range(steps)]


def trajectory_frames(
    robot: Biped,
    t: ArrayLike,
    q: ArrayLike,
    stance_per_sample: str | Sequence[str],
    foot_per_sample: ArrayLike,
) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio configurations of a trajectory given in paper coordinates.

    Parameters
    ----------
    robot : Biped
    t : (N,) array [s]
        Non-decreasing sample times (an impact may repeat an instant).
    q : (N, 5) array [rad]
        Paper coordinates of each sample, relative to that sample's stance leg.
    stance_per_sample : "left", "right" or sequence of N of them
        The stance leg of each sample.
    foot_per_sample : (2,) or (N, 2) array [m]
        World (x, z) of the stance foot of each sample.

    Returns
    -------
    times : (N,) array [s]
    q_pin : (N, nq) array
        Pinocchio configurations with the stance foot at ``foot_per_sample``.

    Raises
    ------
    InvalidArgumentError
        On shapes that do not match, non-finite values, decreasing times or an unknown stance.
    """
    check_robot(robot)
    qs, _ = as_samples(numbers_of("q", q, finite=False), "q", 5)
    n = qs.shape[0]
    times = check_times(t, n)
    if isinstance(stance_per_sample, str):
        stances = np.full(n, check_stance(stance_per_sample), dtype=object)
    else:
        stances = np.asarray(list(stance_per_sample), dtype=object)
        if stances.shape != (n,):
            raise InvalidArgumentError(
                f"stance_per_sample has {stances.shape[0]} entries; expected {n} (one per sample)"
            )
        for s in set(stances.tolist()):
            check_stance(s)
    feet = numbers_of("foot_per_sample", foot_per_sample, finite=False)
    if feet.shape == (2,):
        feet = np.broadcast_to(feet, (n, 2))
    if feet.shape != (n, 2):
        raise InvalidArgumentError(
            f"foot_per_sample has shape {feet.shape}; expected (2,) or ({n}, 2)"
        )
    if not np.all(np.isfinite(feet)):
        raise InvalidArgumentError("foot_per_sample contains NaN or infinite values")
    q_pin = np.empty((n, robot.model.nq))
    for s in STANCES:
        mask = stances == s
        if not np.any(mask):
            continue
        # configuration() places the foot at one point: shift each sample's base afterwards
        block = robot.configuration(qs[mask], s, (0.0, 0.0))
        block[:, :2] += feet[mask]
        q_pin[mask] = block
    return times.copy(), q_pin


def chain_steps(
    robot: Biped,
    t: ArrayLike,
    q: ArrayLike,
    stance: str = "left",
    rise: float = 0.2,
    tread: float = 0.4,
    steps: int = DEFAULT_STEPS,
) -> tuple[np.ndarray, np.ndarray]:
    """Repeat one solved single-support step ``steps`` times up (or down) a flight of stairs.

    Step k (k = 0 .. steps-1) plays the same ``q(t)`` in the stance frame of its own stance leg:
    ``stance`` for even k, the other leg for odd k (a periodic step's final posture relabels to
    its initial one), with that stance foot at world ``(k * tread, k * rise)``. Step k runs over
    ``t + k * T``, T = t[-1] - t[0]; the instant shared by two steps (the impact) is kept once,
    as the last sample of step k.

    Parameters
    ----------
    robot : Biped
    t : (N,) array [s]
        Strictly increasing sample times of one step, N >= 2.
    q : (N, 5) array [rad]
        The step in paper coordinates, ``stance`` being the stance leg of the first step.
    stance : "left" or "right"
    rise : float [m]
        Stair rise h (negative for a descent, 0 on level ground).
    tread : float [m]
        Stair tread w > 0: the stance foot advances by w per step.
    steps : int
        Number of steps K, 1 .. :data:`MAX_STEPS`.

    Returns
    -------
    times : (M,) array [s], M = K (N - 1) + 1
    q_pin : (M, nq) array
    """
    check_robot(robot)
    qs, _ = as_samples(numbers_of("q", q, finite=False), "q", 5)
    n = qs.shape[0]
    times1 = check_times(t, n, strict=True)
    if n < 2:
        raise InvalidArgumentError("t has one sample; a step needs at least two")
    check_stance(stance)
    Stairs(tread=tread, rise=rise)  # finite numbers, tread > 0
    steps = check_steps(steps)
    period = times1[-1] - times1[0]
    ts, qq, stances, feet = [], [], [], []
    for k, s in enumerate(step_stances(stance, int(steps))):
        first = 0 if k == 0 else 1
        ts.append(times1[first:] + k * period)
        qq.append(qs[first:])
        stances.extend([s] * (n - first))
        feet.append(np.tile([k * tread, k * rise], (n - first, 1)))
    return trajectory_frames(
        robot, np.concatenate(ts), np.concatenate(qq), stances, np.concatenate(feet)
    )


def foot_paths(robot: Biped, q_pin: ArrayLike) -> dict[str, np.ndarray]:
    """World (x, y, z) of each foot along a motion: {"left": (M, 3), "right": (M, 3)} [m]."""
    qp, _ = as_samples(q_pin, "q_pin", robot.model.nq)
    model, data = robot.model, robot.model.createData()
    ids = {s: model.getFrameId(robot.legs[s].foot_frame) for s in STANCES}
    out = {s: np.empty((qp.shape[0], 3)) for s in STANCES}
    for i, qi in enumerate(qp):
        pin.forwardKinematics(model, data, qi)
        for s, fid in ids.items():
            out[s][i] = pin.updateFramePlacement(model, data, fid).translation
    return out


def stair_range(robot: Biped, q_pin: ArrayLike, tread: float, margin: int = 1) -> tuple[int, int]:
    """First and last tread index k (tread k centred at x = k * tread) under the feet, +- margin."""
    if not (math.isfinite(tread) and tread > 0):
        raise InvalidArgumentError(f"tread={tread!r}; expected a finite tread > 0 m")
    xs = np.concatenate([p[:, 0] for p in foot_paths(robot, q_pin).values()])
    return (
        int(np.floor(xs.min() / tread + 0.5)) - margin,
        int(np.floor(xs.max() / tread + 0.5)) + margin,
    )


#: The most keyframes a recorded animation holds (each adds about 2.7 kB to an HTML page:
#: 100 steps of 1 s at 30 frames a second are 3,000).
MAX_KEYFRAMES = 6000


def resample(times: np.ndarray, frames: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frames at times[0] + i / fps, plus the final instant (as a fractional frame number), at
    most :data:`MAX_KEYFRAMES` of them."""
    count = (times[-1] - times[0]) * fps + 2
    if count > MAX_KEYFRAMES:
        raise InvalidArgumentError(
            f"{times[-1] - times[0]:g} s at fps={fps:g} is {count:.0f} keyframes; expected at "
            f"most {MAX_KEYFRAMES} (each adds about 2.7 kB to the page): a lower fps or a "
            "shorter motion"
        )
    # at a repeated instant (impact) keep the later sample, so np.interp sees increasing times
    keep = np.append(np.diff(times) > 0, True)
    tk, fk = times[keep], frames[keep]
    duration = tk[-1] - tk[0]
    n = int(np.floor(duration * fps + 1e-9)) + 1
    number = np.arange(n, dtype=float)
    if duration * fps - number[-1] > 1e-6:
        number = np.append(number, duration * fps)
    ts = tk[0] + number / fps
    out = np.column_stack([np.interp(ts, tk, fk[:, j]) for j in range(fk.shape[1])])
    return number, out


def simulation_frames(
    robot: Biped, samples: list[dict], steps: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio frames of a simulated climb: ``samples`` as a simulation.json holds them (per
    step: ``t``, ``q`` in that step's paper coordinates, its ``stance`` leg and stance ``foot``
    position in the world), its first ``steps`` steps (default all, at most
    :data:`MAX_STEPS`)."""
    held = len(samples)
    if steps is not None:
        steps = check_steps(steps)
        if steps > held:
            raise InvalidArgumentError(
                f"steps={steps}: the simulation holds {held} steps; expected at most {held}"
            )
    elif held > MAX_STEPS:
        raise InvalidArgumentError(
            f"the simulation holds {held} steps; a replay shows at most {MAX_STEPS}: choose the "
            "first ones (view --steps K)"
        )
    t, q, st, ft = [], [], [], []
    for s in samples[:steps]:
        n = len(s["t"])
        t += s["t"]
        q += s["q"]
        st += [s["stance"]] * n
        ft += [s["foot"]] * n
    return trajectory_frames(robot, np.array(t), np.array(q), st, np.array(ft))
