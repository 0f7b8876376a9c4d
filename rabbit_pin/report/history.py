"""The solver-history figure of a gait page: the whole solve on one iteration axis, each
multi-start start by its end, then every iteration of the rounds (see :func:`solve_path`)."""

from __future__ import annotations

import math

from .page import LAYOUT

#: A zero violation (the certificate is kept strictly feasible) is drawn on the log axis at
#: most this high, and at least ten times below the smallest positive violation recorded.
VIOLATION_FLOOR = 1e-12
#: The cost axis spans at least this fraction of the cost, so that its ticks need few digits.
MIN_COST_SPAN = 1e-4
#: Colours of the starts (feasible, not feasible, chosen) and of the rounds, in turn: a trace
#: has the same colour on the cost and the violation row.
START_COLOURS = ("#636efa", "#ef553b", "#00cc96")
ROUND_COLOURS = ("#ab63fa", "#ffa15a", "#19d3f3", "#ff6692", "#b6e880", "#ff97ff", "#fecb52")


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def chosen_start(starts: list[dict]) -> dict | None:
    """The start the multi-start chose: the cheapest feasible by (cost rounded to 1e-6, start
    index), the rule of :func:`rabbit_pin.guess.multistart`; None if none was feasible."""
    good = [s for s in starts if s.get("feasible") and _finite(s.get("cost"))]
    return min(good, key=lambda s: (round(s["cost"], 6), s.get("start", 0))) if good else None


def solve_path(sol) -> dict:
    """The whole solve on one iteration axis, from what ``solution.json`` records.

    The starts run side by side from iteration 0, each recorded by its end alone (its final
    cost, dense-grid violation and iterations; ``solver["starts"]``). The rounds after them
    (the certificate, or the optimizer's own rounds, ``solver["rounds"]``) are recorded per
    iteration (``history``) and start where the chosen start ended (after the longest start if
    none was chosen). Returns ``starts`` (records with ``x``), ``chosen`` (or None),
    ``rounds`` (per round: ``name``, ``x``, ``cost``, ``violation`` lists and the dense-grid
    ``check`` at its end as ``(x, violation)`` or None), ``offset`` and ``seeded`` (the starts
    are those of the seed solve, the time-polynomial step an exact-mode solve starts from).
    """
    starts = [dict(s, x=int(s.get("iterations") or 0)) for s in sol.solver.get("starts", [])]
    chosen = chosen_start(starts)
    offset = chosen["x"] if chosen else max((s["x"] for s in starts), default=0)
    hist = [h for h in sol.history if isinstance(h, dict)]
    records = {r.get("round", i): r for i, r in enumerate(sol.solver.get("rounds", []))}
    rounds, x = [], offset
    for r in sorted({h.get("round", 0) for h in hist} | set(records)):
        entries = [h for h in hist if h.get("round", 0) == r]
        rec = records.get(r, {})
        xs = list(range(x + 1, x + 1 + len(entries)))
        x = xs[-1] if xs else x + int(rec.get("iterations") or 0)
        check = (x, rec["dense_violation"]) if _finite(rec.get("dense_violation")) else None
        rounds.append(
            {
                "name": ("certificate" if rec.get("certify") else "round") + f" {r}",
                "x": xs,
                "cost": [h.get("cost") for h in entries],
                "violation": [h.get("violation") for h in entries],
                "check": check,
            }
        )
    seeded = "seed_cost" in sol.solver  # the starts were the seed solve's (exact mode)
    return {
        "starts": starts,
        "chosen": chosen,
        "rounds": rounds,
        "offset": offset,
        "seeded": seeded,
    }


def _cost_axis(costs: list[float]) -> dict:
    """A cost axis with readable ticks: log if the costs span more than two decades, else
    linear over at least :data:`MIN_COST_SPAN` of the cost, ticks of at most 6 digits."""
    costs = [c for c in costs if _finite(c)]
    if not costs:
        return {"title_text": "cost J [N^2 m^2 s]"}
    lo, hi = min(costs), max(costs)
    if lo > 0 and hi / lo > 100:
        return {"title_text": "cost J [N^2 m^2 s] (log)", "type": "log"}
    pad = max(0.05 * (hi - lo), 0.5 * MIN_COST_SPAN * max(abs(lo), abs(hi), 1.0))
    return {
        "title_text": "cost J [N^2 m^2 s]",
        "type": "linear",
        "range": [lo - pad, hi + pad],
        "tickformat": ".6~g",
    }


def _floor(values: list) -> float:
    positive = [v for v in values if _finite(v) and v > 0]
    return min([VIOLATION_FLOOR, *(v / 10 for v in positive)])


def _drawn(values: list, floor: float) -> tuple[list, list]:
    """(y on the log axis, hover text): zeros at ``floor``, missing values left out."""
    ys = [max(float(v), floor) if _finite(v) else None for v in values]
    text = [
        ("0 (drawn at the floor)" if v == 0 else f"{v:.3g}") if _finite(v) else "" for v in values
    ]
    return ys, text


def _start_traces(fig, path: dict, floor: float) -> None:
    """Each start's end as a marker, on the cost row and the violation row."""
    import plotly.graph_objects as go

    chosen, who = path["chosen"], "the seed's " if path["seeded"] else ""
    groups = (
        (f"{who}starts: feasible", lambda s: s.get("feasible") and s is not chosen, "circle", 9),
        (f"{who}starts: not feasible", lambda s: not s.get("feasible"), "x", 10),
        (f"{who}chosen start", lambda s: s is chosen, "star", 15),
    )
    for (name, keep, symbol, size), colour in zip(groups, START_COLOURS, strict=True):
        group = [s for s in path["starts"] if keep(s)]
        if not group:
            continue
        text = [
            f"start {s.get('start')}{' (solved again)' if s.get('retry') else ''}: "
            f"{s['x']} iterations"
            for s in group
        ]
        marker = dict(symbol=symbol, size=size, color=colour)
        for row, key in ((1, "cost"), (2, "violation")):
            vals = [s.get(key) for s in group]
            ys, vtext = _drawn(vals, floor) if row == 2 else (vals, [""] * len(vals))
            ys = [y if _finite(y) else None for y in ys]
            fig.add_trace(
                go.Scatter(
                    x=[s["x"] for s in group],
                    y=ys,
                    mode="markers",
                    name=name,
                    legendgroup=name,
                    showlegend=row == 1,
                    marker=marker,
                    text=[f"{a} {b}".strip() for a, b in zip(text, vtext, strict=True)],
                    hovertemplate=("%{text}, J %{y:.8g}" if row == 1 else "%{text}")
                    + f"<extra>{name}</extra>",
                ),
                row=row,
                col=1,
            )


def _round_traces(fig, path: dict, floor: float) -> None:
    """Each round's cost and violation per iteration, and its dense-grid check at its end."""
    import plotly.graph_objects as go

    for k, rnd in enumerate(path["rounds"]):
        name, colour = rnd["name"], ROUND_COLOURS[k % len(ROUND_COLOURS)]
        fig.add_trace(
            go.Scatter(
                x=rnd["x"],
                y=rnd["cost"],
                name=name,
                mode="lines+markers",
                marker=dict(size=4, color=colour),
                line=dict(color=colour),
                legendgroup=name,
                hovertemplate=f"{name}: J %{{y:.8g}} at iteration %{{x}}<extra></extra>",
            ),
            row=1,
            col=1,
        )
        ys, text = _drawn(rnd["violation"], floor)
        fig.add_trace(
            go.Scatter(
                x=rnd["x"],
                y=ys,
                text=text,
                name=f"{name}: at the samples",
                mode="lines+markers",
                marker=dict(size=4, color=colour),
                line=dict(dash="dot", color=colour),
                legendgroup=name,
                showlegend=False,
                hovertemplate=f"{name}, at the samples: %{{text}}<extra></extra>",
            ),
            row=2,
            col=1,
        )
        if rnd["check"] is not None:
            x, v = rnd["check"]
            ys, text = _drawn([v], floor)
            fig.add_trace(
                go.Scatter(
                    x=[x],
                    y=ys,
                    text=text,
                    mode="markers",
                    name="dense-grid check at a round's end",
                    legendgroup="dense-grid check",
                    showlegend=k == 0,
                    marker=dict(symbol="diamond", size=10, color=colour, line=dict(width=1)),
                    hovertemplate=f"{name}, dense grid: %{{text}}<extra></extra>",
                ),
                row=2,
                col=1,
            )


def history_figure(sol):
    """The whole solve (:func:`solve_path`): each start's end, then every iteration of the
    rounds; cost J above the normalized violation (log, zeros drawn at a floor)."""
    from plotly.subplots import make_subplots

    from rabbit_pin.solution import FEASIBILITY_TOL

    path = solve_path(sol)
    viol = [s.get("violation") for s in path["starts"]]
    costs = [s.get("cost") for s in path["starts"]]
    for rnd in path["rounds"]:
        viol += rnd["violation"] + ([rnd["check"][1]] if rnd["check"] else [])
        costs += rnd["cost"]
    floor = _floor(viol)
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08)
    _start_traces(fig, path, floor)
    _round_traces(fig, path, floor)
    fig.add_hline(
        y=FEASIBILITY_TOL,
        line=dict(color="red", dash="dot", width=1),
        annotation_text=f"feasible: <= {FEASIBILITY_TOL:g}",
        row=2,
        col=1,
    )
    fig.update_yaxes(**_cost_axis(costs), row=1, col=1)
    fig.update_yaxes(
        title_text=f"violation (normalized; 0 drawn at {floor:.0e})",
        type="log",
        exponentformat="power",
        row=2,
        col=1,
    )
    fig.update_xaxes(
        title_text="iteration (the starts side by side from 0, then the rounds)", row=2, col=1
    )
    fig.update_xaxes(rangemode="tozero")
    note = "" if path["starts"] or path["rounds"] else " (nothing recorded)"
    fig.update_layout(title=f"Solver history: the whole solve{note}", **{**LAYOUT, "height": 560})
    return fig
