"""One self-contained HTML page per gait, and an atlas page for a sweep (``rabbit-pin report``).

A gait page holds, with no network needed to open it:

- the verdict (``Solution.success`` / ``message``);
- the metrics table beside the limits, exactly as :meth:`Solution.table` reports them (the rows
  are read from that table, never recomputed), and the solution's own normalized violations;
- the paper's four figures and the solver history as interactive plotly plots (hover values,
  click a legend entry to toggle a trace); the plotly.js bundle is inlined once, in the head;
- the 3D Meshcat replay (the step chained up the stairs, looping), built with
  :class:`rabbit_pin.viewer.Viewer` into a static page and embedded in an ``<iframe srcdoc>``;
- the problem (``ClimbProblem.to_dict()``) and solver settings (long lists summarized).

For a sweep directory (``rows.jsonl`` / ``atlas.csv``, see :mod:`rabbit_pin.sweep`) the report
is one gait page per point that has a saved ``points/<key>/solution.json`` plus an atlas page:
the feasibility/cost map, each point linking to its gait's page.
"""

from __future__ import annotations

import contextlib
import html as _html
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

import rabbit_pin as rp
import rabbit_pin.outputs

__all__ = ["ReportError", "atlas_page", "gait_page", "write_report"]

JOINT_LABELS = ("u2 stance knee", "u3 stance hip", "u4 swing hip", "u5 swing knee")
#: Lists in the solver settings longer than this are summarized as "<N items>".
MAX_LIST = 8
#: Stick figures drawn in the stick diagram.
STICKS = 11
REPLAY_STEPS = 5

_CSS = """
body{font-family:system-ui,sans-serif;margin:0 auto;max-width:1400px;padding:12px 20px;
color:#222;background:#fafafa}
h1{font-size:1.35em;margin:.3em 0}h2{font-size:1.1em;margin:1em 0 .4em}
.verdict{padding:8px 12px;border-radius:6px;font-weight:600;margin:8px 0}
.ok{background:#dff3e3;border:1px solid #7bc48a}.bad{background:#fbe1df;border:1px solid #e08a80}
.top{display:grid;grid-template-columns:minmax(420px,1fr) 1fr;gap:18px;align-items:start}
.figs{display:grid;grid-template-columns:1fr 1fr;gap:12px}
.fig{background:#fff;border:1px solid #ddd;border-radius:6px;padding:4px}
table{border-collapse:collapse;background:#fff;font-size:.9em}
th,td{border:1px solid #ddd;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#eee}td.num{font-family:ui-monospace,monospace;white-space:pre}
iframe{width:100%;height:520px;border:1px solid #ddd;border-radius:6px;background:#fff}
pre{background:#fff;border:1px solid #ddd;padding:8px;overflow:auto;font-size:.85em}
@media (max-width:900px){.top,.figs{grid-template-columns:1fr}}
"""


class ReportError(rp.RabbitPinError):
    """A report could not be made: no such directory, or the page cannot be written."""


def _esc(text: object) -> str:
    return _html.escape(str(text), quote=True)


# ------------------------------------------------------------------------------ pieces
def metrics_rows(sol: rp.Solution) -> list[tuple[str, str, str]]:
    """(metric, this solution, paper / limit) rows of :meth:`Solution.table`, as reported.

    The text table is cut at its header's column positions, so the page shows the very values
    and limits the command line prints.
    """
    lines = sol.table().splitlines()
    head = lines[0]
    c1, c2 = head.index("this solution"), head.index("paper / limit")
    return [(ln[:c1].strip(), ln[c1:c2].strip(), ln[c2:].strip()) for ln in lines[2:] if ln.strip()]


def _summarize(value, depth: int = 0):
    """The solver settings with long lists replaced by '<N items>' (and nested ones cut)."""
    if isinstance(value, dict):
        return {k: _summarize(v, depth + 1) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        if len(value) > MAX_LIST or (depth > 2 and value and isinstance(value[0], (list, dict))):
            return f"<{len(value)} items>"
        return [_summarize(v, depth + 1) for v in value]
    return value


def _json(value) -> str:
    return json.dumps(value, indent=1, default=str)


def _figures(sol: rp.Solution, robot) -> list[tuple[str, object]]:
    """The paper's Figs. 3-6 and the solver history, as plotly figures: [(title, figure)]."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    lim, t = sol.problem.limits, np.asarray(sol.t)
    layout = dict(
        template="plotly_white",
        height=420,
        margin=dict(l=60, r=20, t=50, b=50),
        hovermode="x unified",
        legend=dict(orientation="h", y=-0.18),
    )
    figs = []

    def limit_lines(fig, values, name, **where):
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
    limit_lines(fig, lim.torque, f"torque limit ±{lim.torque:g}")
    fig.update_layout(
        title="Input torques u and tau_v (cf. Fig. 3)",
        xaxis_title="t [s]",
        yaxis_title="torque [N m]",
        **layout,
    )
    figs.append(("torques", fig))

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
        title="Required friction (cf. Fig. 4)", xaxis_title="t [s]", yaxis_title="|Fx|/Fz", **layout
    )
    figs.append(("friction", fig))

    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08)
    for k in range(sol.q.shape[1]):
        color = f"hsl({k * 72},65%,45%)"
        fig.add_trace(
            go.Scatter(
                x=t,
                y=sol.q[:, k],
                name=f"q{k + 1}",
                legendgroup=f"q{k + 1}",
                line=dict(color=color),
            ),
            row=1,
            col=1,
        )
        fig.add_trace(
            go.Scatter(
                x=t,
                y=sol.dq[:, k],
                name=f"dq{k + 1}",
                legendgroup=f"dq{k + 1}",
                line=dict(color=color, dash="dash"),
            ),
            row=2,
            col=1,
        )
    limit_lines(fig, lim.speed, f"speed limit ±{lim.speed:g}", row=2, col=1)
    fig.update_layout(title="Angles q and rates dq (cf. Fig. 5)", **{**layout, "height": 520})
    fig.update_yaxes(title_text="angle [rad]", row=1, col=1)
    fig.update_yaxes(title_text="rate [rad/s]", row=2, col=1)
    fig.update_xaxes(title_text="t [s]", row=2, col=1)
    figs.append(("angles", fig))

    fig = go.Figure()
    prof = np.asarray(sol.problem.stairs.profile())
    floor = float(prof[:, 1].min()) - 0.3
    fig.add_trace(
        go.Scatter(
            x=np.r_[prof[:, 0], prof[-1, 0], prof[0, 0]],
            y=np.r_[prof[:, 1], floor, floor],
            fill="toself",
            mode="lines",
            fillcolor="rgba(150,150,150,0.35)",
            line=dict(color="black", width=1),
            name="stairs",
            hoverinfo="skip",
        )
    )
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
    fig.update_layout(
        title="Stick diagram over the stairs (cf. Fig. 6)",
        xaxis_title="x [m]",
        yaxis_title="z [m]",
        **{**layout, "hovermode": "closest", "height": 520},
    )
    fig.update_yaxes(scaleanchor="x", scaleratio=1)
    figs.append(("stick", fig))

    hist = [h for h in sol.history if isinstance(h, dict)]
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08)
    rounds = sorted({h.get("round", 0) for h in hist})
    for r in rounds:
        idx = [i for i, h in enumerate(hist) if h.get("round", 0) == r]
        it = [i + 1 for i in idx]
        label = f"round {r}"
        fig.add_trace(
            go.Scatter(
                x=it,
                y=[hist[i].get("cost") for i in idx],
                name=f"cost, {label}",
                mode="lines",
                legendgroup=label,
                customdata=[hist[i].get("iteration") for i in idx],
                hovertemplate="cost %{y:.6g} (iteration %{customdata} of the round)",
            ),
            row=1,
            col=1,
        )
        viol = [hist[i].get("violation") for i in idx]
        viol = [v if isinstance(v, (int, float)) and v > 0 else None for v in viol]
        fig.add_trace(
            go.Scatter(
                x=it,
                y=viol,
                name=f"violation, {label}",
                mode="lines",
                legendgroup=label,
                line=dict(dash="dot"),
                hovertemplate="violation %{y:.3g}",
            ),
            row=2,
            col=1,
        )
    fig.update_yaxes(title_text="cost", row=1, col=1)
    fig.update_yaxes(title_text="violation", type="log", row=2, col=1)
    fig.update_xaxes(title_text="iteration (all rounds)", row=2, col=1)
    note = "" if hist else " (no history recorded)"
    fig.update_layout(title=f"Solver history{note}", **{**layout, "height": 520})
    figs.append(("history", fig))
    return figs


def _figure_divs(figs) -> str:
    parts = []
    for name, fig in figs:
        div = fig.to_html(
            full_html=False,
            include_plotlyjs=False,
            div_id=f"fig-{name}",
            config={"responsive": True, "displaylogo": False},
        )
        parts.append(f'<div class="fig" data-figure="{_esc(name)}">{div}</div>')
    return "\n".join(parts)


def _plotly_script() -> str:
    import plotly.offline

    # the bundle, once per page; "</script" cannot occur in it unescaped (checked)
    js = plotly.offline.get_plotlyjs()
    if "</script" in js.lower():  # pragma: no cover - not in any plotly release seen
        js = js.replace("</script", "<\\/script").replace("</SCRIPT", "<\\/SCRIPT")
    return f'<script type="text/javascript">{js}</script>'


def replay_html(sol: rp.Solution, robot, viewer=None, steps: int = REPLAY_STEPS) -> str:
    """The Meshcat replay of the step chained ``steps`` times, as one static HTML page.

    Uses ``viewer`` (a :class:`rabbit_pin.viewer.Viewer` of the same robot) when given, else
    starts a private one on 127.0.0.1 for the time it takes.
    """
    from rabbit_pin.viewer import Viewer, chain_steps

    st = sol.problem.stairs
    times, frames = chain_steps(robot, sol.t, sol.q, sol.problem.stance, st.rise, st.tread, steps)
    ctx = Viewer(robot) if viewer is None else contextlib.nullcontext(viewer)
    with ctx as v:
        v.set_scene(frames, st.rise, st.tread)
        v.record(times, frames, fps=30.0, loop=True)
        return v.static_html("rabbit_pin replay")


def _title(sol: rp.Solution) -> str:
    st, p = sol.problem.stairs, sol.problem
    state = "feasible" if sol.success else "FAILED"
    return (
        f"rabbit_pin {sol.robot}: rise {st.rise:g} m, tread {st.tread:g} m, T {p.duration:g} s, "
        f"degree {p.degree} ({state})"
    )


def gait_page(sol: rp.Solution, robot, viewer=None, back: str | None = None) -> str:
    """The whole HTML page of one gait (see the module docstring)."""
    rows = "".join(
        f"<tr><td>{_esc(a)}</td><td class='num'>{_esc(b)}</td><td class='num'>{_esc(c)}</td></tr>"
        for a, b, c in metrics_rows(sol)
    )
    viol = sol.metrics.get("violations", {})
    vrows = "".join(
        f"<tr><td>{_esc(k)}</td><td class='num'>{float(v):.3g}</td></tr>" for k, v in viol.items()
    )
    limits = sol.problem.to_dict()["limits"]
    lrows = "".join(
        f"<tr><td>{_esc(k)}</td><td class='num'>{_esc(v)}</td></tr>" for k, v in limits.items()
    )
    run = {
        "robot": sol.robot,
        "status": sol.status,
        "iterations": sol.iterations,
        "evaluations": sol.evaluations,
        "wall_time": sol.wall_time,
        "cost": sol.cost,
    }
    replay = replay_html(sol, robot, viewer)
    cls = "ok" if sol.success else "bad"
    word = "feasible optimum" if sol.success else "no feasible optimum"
    title = _title(sol)
    nav = f'<p><a href="{_esc(back)}">&larr; back to the atlas</a></p>' if back else ""
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{_esc(title)}</title>
<style>{_CSS}</style>
{_plotly_script()}
</head><body>
{nav}<h1>{_esc(title)}</h1>
<div id="verdict" class="verdict {cls}" data-success="{str(bool(sol.success)).lower()}">
{_esc(word)}: {_esc(sol.message)}</div>
<div class="top">
<div><h2>Metrics beside the limits</h2>
<table id="metrics"><thead><tr><th>metric</th><th>this solution</th><th>paper / limit</th></tr>
</thead><tbody>{rows}</tbody></table>
<h2>Limits</h2><table id="limits"><tbody>{lrows}</tbody></table>
<h2>Normalized violations on the dense grid</h2>
<table id="violations"><tbody>{vrows}</tbody></table></div>
<div><h2>3D replay ({REPLAY_STEPS} steps, looping; drag to orbit)</h2>
<iframe id="replay" title="Meshcat replay" srcdoc="{_esc(replay)}"></iframe></div>
</div>
<h2>Figures (hover for values, click a legend entry to hide or show a trace)</h2>
<div class="figs">
{_figure_divs(_figures(sol, robot))}
</div>
<div class="figs">
<div><h2>Problem</h2><pre id="problem">{_esc(_json(sol.problem.to_dict()))}</pre></div>
<div><h2>Solver</h2><pre id="solver">{_esc(_json(_summarize({**run, **sol.solver})))}</pre></div>
</div>
</body></html>
"""


# ------------------------------------------------------------------------------ sweeps
def _sweep_rows(directory: Path) -> list[dict]:
    from rabbit_pin.sweep import AXES, read_rows, read_table

    if (directory / "rows.jsonl").exists():
        return list(read_rows(directory / "rows.jsonl").values())
    rows = []
    for r in read_table(directory / "atlas.csv"):
        row = dict(r)
        for k in (*AXES, "cost"):
            with contextlib.suppress(TypeError, ValueError):
                row[k] = float(row[k])
        row["success"] = str(row.get("success")).lower() == "true"
        rows.append(row)
    return rows


def _map_axes(rows: list[dict]) -> tuple[str, str]:
    from rabbit_pin.sweep import AXES

    varying = [a for a in AXES if len({r.get(a) for r in rows}) > 1] or ["rise", "duration"]
    return tuple((varying + [a for a in AXES if a not in varying])[:2])


def atlas_page(
    rows: list[dict], links: dict[int, str], title: str, notes: dict[int, str] | None = None
) -> str:
    """The atlas page: feasibility/cost map (each point links to ``links[row index]``) and a
    table of every point (``notes[row index]`` in place of a missing link)."""
    notes = notes or {}
    import plotly.graph_objects as go

    from rabbit_pin.sweep import AXES

    ax_x, ax_y = _map_axes(rows)

    def hover(r):
        return "<br>".join(
            [f"{a} = {r.get(a)}" for a in AXES]
            + [f"cost = {r.get('cost')}", f"{'feasible' if r.get('success') else 'infeasible'}"]
        )

    fig = go.Figure()
    for ok in (True, False):
        idx = [i for i, r in enumerate(rows) if bool(r.get("success")) == ok]
        if not idx:
            continue
        marker = dict(size=16, symbol="square" if ok else "x", line=dict(width=1))
        if ok:
            marker.update(
                color=[rows[i].get("cost") for i in idx],
                colorscale="Viridis",
                showscale=True,
                colorbar=dict(title="cost J"),
            )
        else:
            marker.update(color="#888")
        fig.add_trace(
            go.Scatter(
                x=[rows[i].get(ax_x) for i in idx],
                y=[rows[i].get(ax_y) for i in idx],
                mode="markers",
                name="feasible (colour: cost)" if ok else "no feasible optimum",
                marker=marker,
                customdata=[links.get(i, "") for i in idx],
                text=[hover(rows[i]) for i in idx],
                hovertemplate="%{text}<extra>click: open the gait</extra>",
            )
        )
    fig.update_layout(
        template="plotly_white",
        title=f"Feasibility and cost over {ax_x} and {ax_y} (click a point to open its gait)",
        xaxis_title=ax_x,
        yaxis_title=ax_y,
        height=560,
        hovermode="closest",
        legend=dict(orientation="h", y=-0.15),
    )
    post = (
        "var gd = document.getElementById('fig-atlas');"
        "gd.on('plotly_click', function(ev) { var u = ev.points[0].customdata;"
        " if (u) { window.location.href = u; } });"
    )
    div = fig.to_html(
        full_html=False,
        include_plotlyjs=False,
        div_id="fig-atlas",
        post_script=post,
        config={"responsive": True, "displaylogo": False},
    )
    trs = []
    for i, r in enumerate(rows):
        cells = "".join(f"<td class='num'>{_esc(r.get(a))}</td>" for a in AXES)
        verdict = "feasible" if r.get("success") else "infeasible"
        link = links.get(i)
        page = (
            f'<a href="{_esc(link)}">gait</a>'
            if link
            else _esc(notes.get(i, "(no solution saved)"))
        )
        cost = r.get("cost")
        cost_s = f"{cost:.6g}" if isinstance(cost, float) and math.isfinite(cost) else _esc(cost)
        trs.append(
            f"<tr>{cells}<td>{verdict}</td><td class='num'>{cost_s}</td>"
            f"<td>{_esc(r.get('message', ''))}</td><td>{page}</td></tr>"
        )
    heads = "".join(f"<th>{a}</th>" for a in AXES)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{_esc(title)}</title>
<style>{_CSS}</style>
{_plotly_script()}
</head><body><h1>{_esc(title)}</h1>
<p>{sum(bool(r.get("success")) for r in rows)} of {len(rows)} points feasible.</p>
<div class="fig" data-figure="atlas">{div}</div>
<h2>Points</h2>
<table id="points"><thead><tr>{heads}<th>verdict</th><th>cost</th><th>message</th><th>page</th>
</tr></thead><tbody>{"".join(trs)}</tbody></table>
</body></html>
"""


# ------------------------------------------------------------------------------ files
def _write(path: Path, text: str) -> Path:
    """Write atomically (temp file in the same folder, then os.replace)."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; a report is for reading
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        raise ReportError(f"cannot write the report {path}: {exc}") from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    return path


class _Robots:
    """Robots by name, loaded once (the solution names its robot)."""

    def __init__(self, robot=None):
        self.given, self.cache = robot, {}

    def __call__(self, name: str):
        if self.given is not None:
            return self.given
        if name not in self.cache:
            try:
                self.cache[name] = rp.load_biped(name)
            except rp.RabbitPinError as exc:
                raise ReportError(
                    f"the solution was solved for robot {name!r}, which cannot be loaded by name "
                    f"({exc}); pass the robot: write_report(DIR, robot=load_biped(URDF))"
                ) from None
        return self.cache[name]


def write_report(directory: str | os.PathLike[str], html=None, robot=None) -> Path:
    """Write the report of a solution directory (or of a sweep directory); returns the page.

    Parameters
    ----------
    directory : path
        A folder with ``solution.json`` (written by climb/descend/walk), or a sweep's folder
        (``rows.jsonl`` / ``atlas.csv``): then one page per point with a saved solution,
        ``DIR/points/<key>/report.html``, and the atlas page linking to them.
    html : path, optional
        The (atlas) page to write; default ``DIR/report.html``.
    robot : Biped, optional
        The robot the solution was solved for; default the built-in robot it names.

    Raises
    ------
    ReportError
        No such directory, or the page cannot be written.
    SolutionFileError
        The directory holds no readable solution.
    """
    d = Path(directory)
    if not d.is_dir():
        raise ReportError(
            f"{d}: no such directory; expected a folder with solution.json or a sweep's rows.jsonl"
        )
    out = Path(html) if html is not None else d / "report.html"
    try:  # before the pages are built
        rp.outputs.check_output_file(out, "the report")
    except rp.errors.OutputError as exc:
        raise ReportError(str(exc)) from None
    robots = _Robots(robot)
    if (d / "rows.jsonl").exists() or (d / "atlas.csv").exists():
        return _write_sweep(d, out, robots)
    sol = rp.Solution.load(d)
    return _write(out, gait_page(sol, robots(sol.robot)))


def _write_sweep(d: Path, out: Path, robots: _Robots) -> Path:
    from rabbit_pin.sweep import point_dir

    rows = _sweep_rows(d)
    links: dict[int, str] = {}
    notes: dict[int, str] = {}
    viewer = None
    try:
        for i, row in enumerate(rows):
            folder = d / point_dir(row)
            if not (folder / "solution.json").exists():
                continue
            try:
                sol = rp.Solution.load(folder)
            except rp.SolutionFileError as exc:  # one bad point does not sink the atlas
                notes[i] = f"(unreadable solution: {exc})"
                continue
            robot = robots(sol.robot)
            if viewer is None or viewer.robot is not robot:
                from rabbit_pin.viewer import Viewer

                if viewer is not None:
                    viewer.close()
                viewer = Viewer(robot)
            page = folder / "report.html"
            back = Path(os.path.relpath(out.parent.resolve() / out.name, folder.resolve()))
            _write(page, gait_page(sol, robot, viewer, back=back.as_posix()))
            links[i] = Path(os.path.relpath(page.resolve(), out.parent.resolve())).as_posix()
    finally:
        if viewer is not None:
            viewer.close()
    settings = {}
    with contextlib.suppress(OSError, ValueError):
        settings = json.loads((d / "sweep.json").read_text())
    title = f"rabbit_pin atlas: {settings.get('robot', 'robot')}, {len(rows)} points ({d.name})"
    return _write(out, atlas_page(rows, links, title, notes))
