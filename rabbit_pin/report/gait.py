"""One gait's page: the verdict, the metrics beside the limits, the figures, the 3D replay,
the problem and the solver settings (see :mod:`rabbit_pin.report`)."""

from __future__ import annotations

import contextlib

import rabbit_pin as rp

from .figures import figures
from .page import CSS, esc, figure_divs, plotly_script, pretty_json, summarize

REPLAY_STEPS = 5
#: The limit (a key of ``metrics["violations"]``) each row of the metrics table reports, by the
#: start of the row's name in :meth:`Solution.table_rows`.
ROW_LIMITS = {
    "max |u|": "torque",
    "max |dq|": "speed",
    "max friction": "friction",
    "min Fz": "normal",
    "max |tau_v|": "tau_v",
    "min clearance": "clearance",
    "min body clearance": "body",
    "periodicity": "periodicity",
    "impact impulse": "impact",
    "old stance foot lift-off": "liftoff",
    "foot offset on its tread": "foot_offset",
}


def metrics_rows(sol: rp.Solution) -> list[tuple[str, str, str]]:
    """(metric, this solution, paper / limit) rows of :meth:`Solution.table`, as it reports them
    (:meth:`Solution.table_rows`): the page shows the very values and limits the command line
    prints (``tests/test_report.py`` checks that these rows, aligned, are that table)."""
    return sol.table_rows()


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
        v.set_scene(frames, st.rise, st.tread, st.foot_offset)
        v.record(times, frames, fps=30.0, loop=True)
        return v.static_html("rabbit_pin replay")


def page_title(sol: rp.Solution) -> str:
    st, p = sol.problem.stairs, sol.problem
    state = "feasible" if sol.success else "FAILED"
    return (
        f"rabbit_pin {sol.robot}: rise {st.rise:g} m, tread {st.tread:g} m, T {p.duration:g} s, "
        f"degree {p.degree} ({state})"
    )


VIOLATED = " class='violated'"


def violated(sol: rp.Solution) -> dict[str, float]:
    """The limits violated on the dense grid, each with its violation in its own units: those
    whose normalized violation exceeds the feasibility tolerance (the verdict's test)."""
    from rabbit_pin.solution import FEASIBILITY_TOL

    phys = sol.metrics.get("violations", {})
    norm = sol.metrics.get("normalized_violations", phys)
    return {k: float(v) for k, v in phys.items() if float(norm.get(k, v)) > FEASIBILITY_TOL}


def row_limit(name: str) -> str | None:
    """The limit a metrics row reports (:data:`ROW_LIMITS`), "any" for the max violation."""
    if name.startswith("max violation"):
        return "any"
    return next((k for start, k in ROW_LIMITS.items() if name.startswith(start)), None)


def row_check(name: str, bad: dict[str, float], checked) -> tuple[str, str]:
    """(row class, the check cell) of a metrics row: "violated by ..." or "met" for a row whose
    limit is among the ``checked`` ones, empty for the others (no limit, or not required)."""
    limit = row_limit(name)
    if limit is None or (limit != "any" and limit not in checked):
        return "", ""
    if limit == "any":
        hit = sorted(bad)
        return ("violated", "violated: " + ", ".join(hit)) if hit else ("met", "met")
    if limit in bad:
        return "violated", f"violated by {bad[limit]:.3g}"
    return "met", "met"


def tables(sol: rp.Solution) -> tuple[str, str, str]:
    """The ``<tr>``s of the metrics (a violated limit's row of class ``violated``, with how
    much in its own units), limits and normalized violations tables."""
    bad, checked = violated(sol), sol.metrics.get("violations", {})
    trs = []
    for a, b, c in metrics_rows(sol):
        cls, check = row_check(a, bad, checked)
        attr = f" class='{cls}' data-limit='{esc(row_limit(a))}'" if cls else ""
        trs.append(
            f"<tr{attr}><td>{esc(a)}</td><td class='num'>{esc(b)}</td>"
            f"<td class='num'>{esc(c)}</td><td class='check'>{esc(check)}</td></tr>"
        )
    rows = "".join(trs)
    limits = sol.problem.to_dict()["limits"]
    lrows = "".join(
        f"<tr><td>{esc(k)}</td><td class='num'>{esc(v)}</td></tr>" for k, v in limits.items()
    )
    # each limit's violation in its own units and divided by its scale (the max_violation of
    # the verdict); a solution saved before the normalized ones were recorded shows '-'
    phys = sol.metrics.get("violations", {})
    norm = sol.metrics.get("normalized_violations", {})
    vrows = "".join(
        f"<tr{VIOLATED if k in bad else ''}><td>{esc(k)}</td><td class='num'>{float(v):.3g}</td>"
        f"<td class='num'>{f'{float(norm[k]):.3g}' if k in norm else '-'}</td></tr>"
        for k, v in phys.items()
    )
    return rows, lrows, vrows


def solver_settings(sol: rp.Solution) -> dict:
    """The run's outcome and the solver's settings, long lists summarized."""
    run = {
        "robot": sol.robot,
        "status": sol.status,
        "iterations": sol.iterations,
        "evaluations": sol.evaluations,
        "wall_time": sol.wall_time,
        "cost": sol.cost,
    }
    return summarize({**run, **sol.solver})


def gait_page(sol: rp.Solution, robot, viewer=None, back: str | None = None) -> str:
    """The whole HTML page of one gait (see :mod:`rabbit_pin.report`); ``back`` links to the
    atlas."""
    rows, lrows, vrows = tables(sol)
    replay = replay_html(sol, robot, viewer)
    cls = "ok" if sol.success else "bad"
    word = "feasible optimum" if sol.success else "no feasible optimum"
    title = page_title(sol)
    nav = f'<p><a href="{esc(back)}">&larr; back to the atlas</a></p>' if back else ""
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{esc(title)}</title>
<style>{CSS}</style>
{plotly_script()}
</head><body>
{nav}<h1>{esc(title)}</h1>
<div id="verdict" class="verdict {cls}" data-success="{str(bool(sol.success)).lower()}">
{esc(word)}: {esc(sol.message)}</div>
<div class="top">
<div><h2>Metrics beside the limits</h2>
<table id="metrics"><thead><tr><th>metric</th><th>this solution</th><th>paper / limit</th>
<th title="the limit on the dense grid">check</th></tr>
</thead><tbody>{rows}</tbody></table>
<h2>Limits</h2><table id="limits"><tbody>{lrows}</tbody></table>
<h2>Violations on the dense grid</h2>
<table id="violations"><thead><tr><th>limit</th><th>in its units</th><th>normalized</th></tr>
</thead><tbody>{vrows}</tbody></table></div>
<div><h2>3D replay ({REPLAY_STEPS} steps, looping; drag to orbit)</h2>
<iframe id="replay" title="Meshcat replay" srcdoc="{esc(replay)}"></iframe></div>
</div>
<h2>Figures (hover for values, click a legend entry to hide or show a trace)</h2>
<div class="figs">
{figure_divs(figures(sol, robot))}
</div>
<div class="figs">
<div><h2>Problem</h2><pre id="problem">{esc(pretty_json(sol.problem.to_dict()))}</pre></div>
<div><h2>Solver</h2><pre id="solver">{esc(pretty_json(solver_settings(sol)))}</pre></div>
</div>
</body></html>
"""
