"""A sweep's atlas page: the feasibility/cost map over the two varying axes, each point linking
to its gait's page, and the table of every point."""

from __future__ import annotations

import contextlib
import math
from pathlib import Path

from rabbit_pin.sweep import AXES, read_table
from rabbit_pin.sweep import sweep_rows as recorded_rows

from .page import CSS, PLOTLY_CONFIG, esc, plotly_script

#: Opens a clicked point's gait page (its customdata).
CLICK_SCRIPT = (
    "var gd = document.getElementById('fig-atlas');"
    "gd.on('plotly_click', function(ev) { var u = ev.points[0].customdata;"
    " if (u) { window.location.href = u; } });"
)


def sweep_rows(directory: Path) -> list[dict]:
    """The sweep's rows, from ``rows.jsonl`` or else ``atlas.csv`` (numbers and verdicts read)."""
    if (directory / "rows.jsonl").exists():
        return list(recorded_rows(directory).values())
    rows = []
    for r in read_table(directory / "atlas.csv"):
        row = dict(r)
        for k in (*AXES, "cost"):
            with contextlib.suppress(TypeError, ValueError):
                row[k] = float(row[k])
        row["success"] = str(row.get("success")).lower() == "true"
        rows.append(row)
    return rows


def map_axes(rows: list[dict]) -> tuple[str, str]:
    """The map's (x, y) axes: the first two that vary (else rise and duration)."""
    varying = [a for a in AXES if len({r.get(a) for r in rows}) > 1] or ["rise", "duration"]
    return tuple((varying + [a for a in AXES if a not in varying])[:2])


def hover(row: dict) -> str:
    return "<br>".join(
        [f"{a} = {row.get(a)}" for a in AXES]
        + [f"cost = {row.get('cost')}", f"{'feasible' if row.get('success') else 'infeasible'}"]
    )


def atlas_figure(rows: list[dict], links: dict[int, str]):
    """The feasibility/cost map: feasible points coloured by cost, the others grey crosses."""
    import plotly.graph_objects as go

    ax_x, ax_y = map_axes(rows)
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
    return fig


def point_rows(rows: list[dict], links: dict[int, str], notes: dict[int, str]) -> str:
    """The ``<tr>``s of the points table: axes, verdict, cost, message, link (or note)."""
    trs = []
    for i, r in enumerate(rows):
        cells = "".join(f"<td class='num'>{esc(r.get(a))}</td>" for a in AXES)
        verdict = "feasible" if r.get("success") else "infeasible"
        link = links.get(i)
        page = (
            f'<a href="{esc(link)}">gait</a>' if link else esc(notes.get(i, "(no solution saved)"))
        )
        cost = r.get("cost")
        cost_s = f"{cost:.6g}" if isinstance(cost, float) and math.isfinite(cost) else esc(cost)
        trs.append(
            f"<tr>{cells}<td>{verdict}</td><td class='num'>{cost_s}</td>"
            f"<td>{esc(r.get('message', ''))}</td><td>{page}</td></tr>"
        )
    return "".join(trs)


def atlas_page(
    rows: list[dict], links: dict[int, str], title: str, notes: dict[int, str] | None = None
) -> str:
    """The atlas page: feasibility/cost map (each point links to ``links[row index]``) and a
    table of every point (``notes[row index]`` in place of a missing link)."""
    div = atlas_figure(rows, links).to_html(
        full_html=False,
        include_plotlyjs=False,
        div_id="fig-atlas",
        post_script=CLICK_SCRIPT,
        config=PLOTLY_CONFIG,
    )
    heads = "".join(f"<th>{a}</th>" for a in AXES)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{esc(title)}</title>
<style>{CSS}</style>
{plotly_script()}
</head><body><h1>{esc(title)}</h1>
<p>{sum(bool(r.get("success")) for r in rows)} of {len(rows)} points feasible.</p>
<div class="fig" data-figure="atlas">{div}</div>
<h2>Points</h2>
<table id="points"><thead><tr>{heads}<th>verdict</th><th>cost</th><th>message</th><th>page</th>
</tr></thead><tbody>{point_rows(rows, links, notes or {})}</tbody></table>
</body></html>
"""
