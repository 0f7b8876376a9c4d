"""The plotly figures of a gait page: the paper's Figs. 3-6 and the solver history
(:mod:`.history`), one function per figure, each ``(solution[, robot]) -> plotly Figure``."""

from __future__ import annotations

import numpy as np

from .history import history_figure
from .page import LAYOUT

JOINT_LABELS = ("u2 stance knee", "u3 stance hip", "u4 swing hip", "u5 swing knee")
#: Stick figures drawn in the stick diagram.
STICKS = 11


def limit_lines(fig, t, values, name: str, **where) -> None:
    """Dotted red lines at +-each of ``values`` over ``t``, one legend entry for them all."""
    import plotly.graph_objects as go

    for k, v in enumerate(sorted({float(x) for x in np.ravel(values)})):
        for s in (1.0, -1.0):
            fig.add_trace(
                go.Scatter(
                    x=[t[0], t[-1]],
                    y=[s * v, s * v],
                    mode="lines",
                    name=name,
                    legendgroup=name,
                    showlegend=(s > 0 and k == 0),
                    line=dict(color="red", dash="dot", width=1),
                ),
                **where,
            )


def torques_figure(sol):
    """The input torques u and tau_v beside the torque limit (cf. Fig. 3)."""
    import plotly.graph_objects as go

    lim, t = sol.problem.limits, np.asarray(sol.t)
    fig = go.Figure()
    for i in range(sol.u.shape[1]):
        fig.add_trace(go.Scatter(x=t, y=sol.u[:, i], name=JOINT_LABELS[i], mode="lines"))
    fig.add_trace(
        go.Scatter(
            x=t,
            y=sol.tau_v,
            name="tau_v (zero dynamics)",
            mode="lines",
            line=dict(color="black", dash="dash"),
        )
    )
    limit_lines(fig, t, lim.torque, f"torque limit ±{lim.torque:g}")
    fig.update_layout(
        title="Input torques u and tau_v (cf. Fig. 3)",
        xaxis_title="t [s]",
        yaxis_title="torque [N m]",
        **LAYOUT,
    )
    return fig


def friction_figure(sol):
    """The required friction |Fx|/Fz beside mu (cf. Fig. 4)."""
    import plotly.graph_objects as go

    lim, t = sol.problem.limits, np.asarray(sol.t)
    fig = go.Figure()
    with np.errstate(divide="ignore", invalid="ignore"):  # Fz = 0 in a failed solve
        friction = np.abs(sol.grf[:, 0]) / sol.grf[:, 1]
    fig.add_trace(go.Scatter(x=t, y=friction, name="required |Fx|/Fz"))
    fig.add_trace(
        go.Scatter(
            x=[t[0], t[-1]],
            y=[lim.mu, lim.mu],
            mode="lines",
            name=f"mu = {lim.mu:g}",
            line=dict(color="red", dash="dot"),
        )
    )
    fig.update_layout(
        title="Required friction (cf. Fig. 4)", xaxis_title="t [s]", yaxis_title="|Fx|/Fz", **LAYOUT
    )
    return fig


def angles_figure(sol):
    """The angles q above the rates dq and their speed limit (cf. Fig. 5)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    lim, t = sol.problem.limits, np.asarray(sol.t)
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08)
    for k in range(sol.q.shape[1]):
        color = f"hsl({k * 72},65%,45%)"
        for row, (x, name, dash) in enumerate(((sol.q, "q", None), (sol.dq, "dq", "dash")), 1):
            fig.add_trace(
                go.Scatter(
                    x=t,
                    y=x[:, k],
                    name=f"{name}{k + 1}",
                    legendgroup=f"{name}{k + 1}",
                    line=dict(color=color, dash=dash),
                ),
                row=row,
                col=1,
            )
    limit_lines(fig, t, lim.speed, f"speed limit ±{lim.speed:g}", row=2, col=1)
    fig.update_layout(title="Angles q and rates dq (cf. Fig. 5)", **{**LAYOUT, "height": 520})
    fig.update_yaxes(title_text="angle [rad]", row=1, col=1)
    fig.update_yaxes(title_text="rate [rad/s]", row=2, col=1)
    fig.update_xaxes(title_text="t [s]", row=2, col=1)
    return fig


def stairs_trace(stairs):
    """The stairs' profile, filled down to 0.3 m below its lowest tread."""
    import plotly.graph_objects as go

    prof = np.asarray(stairs.profile())
    floor = float(prof[:, 1].min()) - 0.3
    return go.Scatter(
        x=np.r_[prof[:, 0], prof[-1, 0], prof[0, 0]],
        y=np.r_[prof[:, 1], floor, floor],
        fill="toself",
        mode="lines",
        fillcolor="rgba(150,150,150,0.35)",
        line=dict(color="black", width=1),
        name="stairs",
        hoverinfo="skip",
    )


def stick_figure(sol, robot):
    """:data:`STICKS` stick figures of the step and the swing foot's path over the stairs
    (cf. Fig. 6)."""
    import plotly.graph_objects as go

    t = np.asarray(sol.t)
    fig = go.Figure()
    fig.add_trace(stairs_trace(sol.problem.stairs))
    pts = robot.points(sol.q, sol.problem.stance)
    chains = (
        ("stance leg + torso", ("stance_foot", "stance_knee", "hip", "head"), "#1f77b4"),
        ("swing leg", ("hip", "swing_knee", "swing_foot"), "#ff7f0e"),
    )
    for name, chain, color in chains:
        xs, ys, text = [], [], []
        for i in np.linspace(0, len(t) - 1, STICKS).astype(int):
            xy = np.array([pts[n][i] for n in chain])
            xs += [*xy[:, 0], None]
            ys += [*xy[:, 1], None]
            text += [f"t = {t[i]:.3f} s"] * len(chain) + [""]
        fig.add_trace(
            go.Scatter(
                x=xs,
                y=ys,
                text=text,
                mode="lines+markers",
                name=name,
                line=dict(color=color, width=2),
                marker=dict(size=4),
                hovertemplate="%{text}<br>x %{x:.3f} m, z %{y:.3f} m<extra></extra>",
            )
        )
    sw = pts["swing_foot"]
    fig.add_trace(
        go.Scatter(
            x=sw[:, 0],
            y=sw[:, 1],
            name="swing foot path",
            mode="lines",
            line=dict(color="red", dash="dot", width=1),
        )
    )
    fig.add_trace(posture_trace(pts))
    fig.update_layout(
        title=stick_title(sol),
        xaxis_title="x [m]",
        yaxis_title="z [m]",
        **{**LAYOUT, "hovermode": "closest", "height": 520},
    )
    fig.update_yaxes(scaleanchor="x", scaleratio=1)
    return fig


def posture_trace(pts: dict):
    """The lift-off posture, drawn over the stick figures (the whole body, bold)."""
    import plotly.graph_objects as go

    chain = ("stance_foot", "stance_knee", "hip", "head", "hip", "swing_knee", "swing_foot")
    xy = np.array([pts[n][0] for n in chain])
    return go.Scatter(
        x=xy[:, 0], y=xy[:, 1], mode="lines+markers", name="lift-off posture q(0)",
        line=dict(color="black", width=4), marker=dict(size=6),
    )  # fmt: skip


def stick_title(sol) -> str:
    """The stick diagram's title: with the torso's lean over the step and, for an optimized
    posture, q(0) and where the feet stand on their treads."""
    title = "Stick diagram over the stairs (cf. Fig. 6)"
    lean = sol.metrics.get("torso_lean_range")
    if lean is not None:
        title += f"; torso lean {lean[0]:.3f} to {lean[1]:.3f} rad"
    p = sol.problem
    if p.free_posture:
        q0 = ", ".join(f"{v:.3f}" for v in p.q_start)
        title += (
            f"<br>lift-off posture optimized: q(0) = ({q0}) rad; feet "
            f"{p.stairs.foot_offset:+.3f} m from their treads' middles"
        )
    return title


def figures(sol, robot) -> list[tuple[str, object]]:
    """The paper's Figs. 3-6 and the solver history, as plotly figures: [(name, figure)]."""
    return [
        ("torques", torques_figure(sol)),
        ("friction", friction_figure(sol)),
        ("angles", angles_figure(sol)),
        ("stick", stick_figure(sol, robot)),
        ("history", history_figure(sol)),
    ]
