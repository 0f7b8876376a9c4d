"""One gait's page: the verdict, the metrics beside the limits, the figures, the 3D replay,
the problem and the solver settings (see :mod:`rabbit_pin.report`)."""

from __future__ import annotations

import contextlib

import rabbit_pin as rp

from .figures import figures
from .page import CSS, esc, figure_divs, plotly_script, pretty_json, summarize

REPLAY_STEPS = 5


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


def tables(sol: rp.Solution) -> tuple[str, str, str]:
    """The ``<tr>``s of the metrics, limits and normalized violations tables."""
    rows = "".join(
        f"<tr><td>{esc(a)}</td><td class='num'>{esc(b)}</td><td class='num'>{esc(c)}</td></tr>"
        for a, b, c in metrics_rows(sol)
    )
    limits = sol.problem.to_dict()["limits"]
    lrows = "".join(
        f"<tr><td>{esc(k)}</td><td class='num'>{esc(v)}</td></tr>" for k, v in limits.items()
    )
    # each limit's violation in its own units and divided by its scale (the max_violation of
    # the verdict); a solution saved before the normalized ones were recorded shows '-'
    phys = sol.metrics.get("violations", {})
    norm = sol.metrics.get("normalized_violations", {})
    vrows = "".join(
        f"<tr><td>{esc(k)}</td><td class='num'>{float(v):.3g}</td>"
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
<table id="metrics"><thead><tr><th>metric</th><th>this solution</th><th>paper / limit</th></tr>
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
