"""One self-contained HTML page per gait, and an atlas page for a sweep (``rabbit-pin report``).

A gait page (:mod:`.gait`) holds, with no network needed to open it:

- the verdict (``Solution.success`` / ``message``);
- the metrics table beside the limits, row for row the values and limits :meth:`Solution.table`
  prints (:func:`metrics_rows`), and the solution's violations, in their units and normalized;
- the paper's four figures and the solver history (the whole solve: each start's end, then
  the rounds; :mod:`.history`) as interactive plotly plots (hover values, click a legend entry
  to toggle a trace; :mod:`.figures`); the plotly.js bundle is inlined once, in the head
  (:mod:`.page`); a violated limit's row of the metrics table is marked;
- the 3D Meshcat replay (the step chained up the stairs, looping), built with
  :class:`rabbit_pin.viewer.Viewer` into a static page and embedded in an ``<iframe srcdoc>``;
- the problem (``ClimbProblem.to_dict()``) and solver settings (long lists summarized).

For a sweep directory (``rows.jsonl`` / ``atlas.csv``, see :mod:`rabbit_pin.sweep`) the report
is one gait page per point that has a saved ``points/<key>/solution.json`` plus an atlas page
(:mod:`.atlas`): the feasibility/cost map (the cost over the one axis of a one-axis sweep),
each point linking to its gait's page, and the points in grid order.
"""

from __future__ import annotations

from rabbit_pin.errors import ReportError

from .atlas import atlas_page
from .gait import gait_page, metrics_rows, replay_html
from .write import write_report

__all__ = ["ReportError", "atlas_page", "gait_page", "metrics_rows", "replay_html", "write_report"]
