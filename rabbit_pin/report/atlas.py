"""A sweep's atlas page: the feasibility/cost map over the two varying axes (the cost over the
one varying axis, for a one-axis sweep), each point linking to its gait's page, and the table
of every point in grid order."""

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


#: What the map can be coloured by (its dropdown): (row key, the colour bar's title).
COLOURS = (("cost", "cost"), ("cot_mechanical", "COT"), ("cot_electrical", "electrical COT"))


def sweep_rows(directory: Path) -> list[dict]:
    """The sweep's rows, from ``rows.jsonl`` or else ``atlas.csv`` (numbers and verdicts read)."""
    if (directory / "rows.jsonl").exists():
        return list(recorded_rows(directory).values())
    rows = []
    for r in read_table(directory / "atlas.csv"):
        row = dict(r)
        for k in (*AXES, "cost", *(key for key, _ in COLOURS)):
            with contextlib.suppress(TypeError, ValueError):
                row[k] = float(row[k])
        row["success"] = str(row.get("success")).lower() == "true"
        rows.append(row)
    return rows


def varying_axes(rows: list[dict]) -> list[str]:
    """The axes (of :data:`~rabbit_pin.sweep.AXES`, in that order) whose value differs
    between rows."""
    return [a for a in AXES if len({r.get(a) for r in rows}) > 1]


def map_axes(rows: list[dict]) -> tuple[str, ...]:
    """The map's axes: the first two that vary; one for a sweep along one axis (then the map
    is the cost over it); ``("rise",)`` for a single point."""
    return tuple(varying_axes(rows)[:2]) or ("rise",)


def _number(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def grid_order(rows: list[dict]) -> list[int]:
    """Row indices sorted by the axes' values (rise, tread, duration, mu), as numbers."""

    def key(i: int):
        return tuple((math.isnan(v), v) for v in (_number(rows[i].get(a)) for a in AXES))

    return sorted(range(len(rows)), key=key)


def hover(row: dict) -> str:
    return "<br>".join(
        [f"{a} = {row.get(a)}" for a in AXES]
        + [f"cost = {row.get('cost')}", f"{'feasible' if row.get('success') else 'infeasible'}"]
    )


def _cost_or(row: dict, default: float) -> float:
    cost = _number(row.get("cost"))
    return cost if math.isfinite(cost) else default


def atlas_figure(rows: list[dict], links: dict[int, str]):
    """The feasibility/cost map: feasible points coloured by cost, the others grey crosses;
    over one axis (a one-axis sweep) the cost against it, an infeasible point without a
    finite cost drawn at the lowest cost."""
    import plotly.graph_objects as go

    axes = map_axes(rows)
    one = len(axes) == 1
    low = min((_cost_or(r, math.inf) for r in rows), default=0.0)
    low = low if math.isfinite(low) else 0.0
    fig, menu = go.Figure(), None
    for ok in (True, False):
        idx = [i for i in grid_order(rows) if bool(rows[i].get("success")) == ok]
        if not idx:
            continue
        marker = dict(size=12 if one else 16, symbol="square" if ok else "x", line=dict(width=1))
        if ok:
            marker.update(
                color=[rows[i].get("cost") for i in idx],
                colorscale="Viridis",
                showscale=True,
                colorbar=dict(title="cost J"),
            )
        else:
            marker.update(color="#888")
        if ok:
            menu = colour_menu(rows, idx)
        y = [_cost_or(rows[i], low) for i in idx] if one else [rows[i].get(axes[1]) for i in idx]
        fig.add_trace(
            go.Scatter(
                x=[rows[i].get(axes[0]) for i in idx],
                y=y,
                mode="lines+markers" if one and ok else "markers",
                name="feasible (colour: cost)" if ok else "no feasible optimum",
                marker=marker,
                customdata=[links.get(i, "") for i in idx],
                text=[hover(rows[i]) for i in idx],
                hovertemplate="%{text}<extra>click: open the gait</extra>",
            )
        )
    over = axes[0] if one else f"{axes[0]} and {axes[1]}"
    fig.update_layout(
        template="plotly_white",
        title=f"Feasibility and cost over {over} (click a point to open its gait)",
        xaxis_title=axes[0],
        yaxis_title="cost J [N^2 m^2 s]" if one else axes[1],
        height=560,
        hovermode="closest",
        legend=dict(orientation="h", y=-0.15),
        updatemenus=menu,
    )
    return fig


def colour_menu(rows: list[dict], idx: list[int]) -> list[dict] | None:
    """The map's dropdown: colour the feasible points (the first trace, rows ``idx``) by each
    of :data:`COLOURS` that some of them have (None if only the cost)."""
    options = [
        (key, title)
        for key, title in COLOURS
        if any(math.isfinite(_number(rows[i].get(key))) for i in idx)
    ]
    if len(options) < 2:
        return None
    buttons = [
        dict(
            label=f"colour: {title}",
            method="restyle",
            args=[
                {
                    "marker.color": [[rows[i].get(key) for i in idx]],
                    "marker.colorbar.title.text": title,
                },
                [0],
            ],
        )
        for key, title in options
    ]
    return [dict(buttons=buttons, direction="down", x=1.0, xanchor="right", y=1.15)]


def _figure(value, missing: str | None = None) -> str:
    """A number of the points table (6 digits), or the cell's text as it is (``missing`` for
    none)."""
    ok = isinstance(value, float) and math.isfinite(value)
    return f"{value:.6g}" if ok else esc(missing if value is None and missing else value)


def point_rows(rows: list[dict], links: dict[int, str], notes: dict[int, str]) -> str:
    """The ``<tr>``s of the points table in grid order (:func:`grid_order`): axes, verdict,
    cost, mechanical COT, message, link (or note)."""
    trs = []
    for i in grid_order(rows):
        r = rows[i]
        cells = "".join(f"<td class='num'>{esc(r.get(a))}</td>" for a in AXES)
        verdict = "feasible" if r.get("success") else "infeasible"
        link = links.get(i)
        page = (
            f'<a href="{esc(link)}">gait</a>' if link else esc(notes.get(i, "(no solution saved)"))
        )
        cost_s, cot_s = _figure(r.get("cost")), _figure(r.get("cot_mechanical"), "-")
        trs.append(
            f"<tr>{cells}<td>{verdict}</td><td class='num'>{cost_s}</td>"
            f"<td class='num'>{cot_s}</td>"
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
<table id="points"><thead><tr>{heads}<th>verdict</th><th>cost</th><th>COT</th><th>message</th>
<th>page</th>
</tr></thead><tbody>{point_rows(rows, links, notes or {})}</tbody></table>
</body></html>
"""
