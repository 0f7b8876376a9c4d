"""Matplotlib figures of a solution (the paper's Figs. 3-6), written as PNG files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .model import Biped
from .solution import Solution

JOINT_LABELS = ("u2 stance knee", "u3 stance hip", "u4 swing hip", "u5 swing knee")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_figures(robot: Biped, sol: Solution, directory: str | Path) -> list[Path]:
    """Write torques.png, friction.png, angles.png and stick.png (each atomically); return their
    paths."""
    from .outputs import check_output_dir

    plt = _pyplot()
    out = check_output_dir(directory, "the figures")
    lim = sol.problem.limits
    t = sol.t
    paths = []

    fig, ax = plt.subplots(figsize=(7, 4))
    for i in range(4):
        ax.plot(t, sol.u[:, i], label=JOINT_LABELS[i])
    ax.plot(t, sol.tau_v, "k--", label="tau_v (zero dynamics)")
    for s in (1, -1):
        ax.axhline(s * lim.torque, color="r", lw=0.8, ls=":")
    ax.set(xlabel="t [s]", ylabel="torque [N m]", title="Input torques and tau_v (cf. Fig. 3)")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "torques.png"))

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, np.abs(sol.grf[:, 0]) / sol.grf[:, 1], label="required |Fx|/Fz")
    ax.axhline(lim.mu, color="r", ls=":", label=f"mu = {lim.mu:g}")
    ax.set(xlabel="t [s]", ylabel="friction", title="Required friction (cf. Fig. 4)")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "friction.png"))

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for k in range(5):
        a1.plot(t, sol.q[:, k], label=f"q{k + 1}")
        a2.plot(t, sol.dq[:, k], label=f"dq{k + 1}")
    for s in (1, -1):
        a2.axhline(s * lim.speed, color="r", lw=0.8, ls=":")
    a1.set(ylabel="angle [rad]", title="Angles and angular velocities (cf. Fig. 5)")
    a2.set(xlabel="t [s]", ylabel="rate [rad/s]")
    a1.legend(fontsize=8, ncol=5)
    paths.append(_save(fig, out / "angles.png"))

    fig, ax = plt.subplots(figsize=(7, 6))
    pts = robot.points(sol.q, sol.problem.stance)
    st = sol.problem.stairs
    first, last = st.flight(np.concatenate([pts[n] for n in ("head", "swing_foot", "hip")]))
    w = st.tread
    reach = np.concatenate([pts[n][:, 0] for n in pts])
    reach = reach + st.foot_offset  # from the stance tread's middle
    first = max(first, int(np.floor(reach.min() / w + 0.5)) - 1)  # the treads under the robot
    last = min(last, int(np.ceil(reach.max() / w - 0.5)) + 1)
    prof = st.profile(0.3, min(first, -1), max(last, 1))
    ax.fill_between(prof[:, 0], prof[:, 1], prof[:, 1].min() - 0.3, step=None, color="0.85")
    ax.plot(prof[:, 0], prof[:, 1], "k", lw=1)
    chain_st = ("stance_foot", "stance_knee", "hip", "head")
    chain_sw = ("hip", "swing_knee", "swing_foot")
    for i in np.linspace(0, len(t) - 1, 11).astype(int):
        ax.plot(*np.array([pts[n][i] for n in chain_st]).T, "-", color="tab:blue", lw=1.2)
        ax.plot(*np.array([pts[n][i] for n in chain_sw]).T, "-", color="tab:orange", lw=1.2)
    ax.plot(*pts["swing_foot"].T, "r:", lw=1, label="swing foot path")
    ax.set_aspect("equal")
    ax.set(xlabel="x [m]", ylabel="z [m]", title="Stick diagram (cf. Fig. 6)")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "stick.png"))
    return paths


def _save(fig, path: Path) -> Path:
    """Save a figure atomically (temporary name, then rename) and close it."""
    from .outputs import replace_with

    fig.tight_layout()
    replace_with(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path
