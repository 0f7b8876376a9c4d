"""The HTML pieces every report page shares: the style sheet, escaping, the inlined plotly.js
bundle, plotly figures as ``<div>``s, the solver settings summarized, and the atomic write."""

from __future__ import annotations

import contextlib
import html
import json
import os
import tempfile
from pathlib import Path

from rabbit_pin.errors import ReportError

#: Lists in the solver settings longer than this are summarized as "<N items>".
MAX_LIST = 8

CSS = """
body{font-family:system-ui,sans-serif;margin:0 auto;max-width:1400px;padding:12px 20px;
color:#222;background:#fafafa}
h1{font-size:1.35em;margin:.3em 0}h2{font-size:1.1em;margin:1em 0 .4em}
.verdict{padding:8px 12px;border-radius:6px;font-weight:600;margin:8px 0}
.ok{background:#dff3e3;border:1px solid #7bc48a}.bad{background:#fbe1df;border:1px solid #e08a80}
.top{display:grid;grid-template-columns:minmax(0,1.5fr) minmax(0,1fr);gap:18px;
align-items:start}.top>div{overflow-x:auto}
.figs{display:grid;grid-template-columns:1fr 1fr;gap:12px}
.fig{background:#fff;border:1px solid #ddd;border-radius:6px;padding:4px}
table{border-collapse:collapse;background:#fff;font-size:.9em}
th,td{border:1px solid #ddd;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#eee}td.num{font-family:ui-monospace,monospace;white-space:pre}
tr.violated td{background:#fbe1df}tr.violated td.check{color:#a01b0e;font-weight:600}
td.check{color:#2d7a3e;white-space:nowrap}
iframe{width:100%;height:520px;border:1px solid #ddd;border-radius:6px;background:#fff}
pre{background:#fff;border:1px solid #ddd;padding:8px;overflow:auto;font-size:.85em}
@media (max-width:900px){.top,.figs{grid-template-columns:1fr}}
"""

#: plotly's config of every figure on a page.
PLOTLY_CONFIG = {"responsive": True, "displaylogo": False}
#: The plotly layout every figure of a gait page starts from.
LAYOUT = dict(
    template="plotly_white",
    height=420,
    margin=dict(l=60, r=20, t=50, b=50),
    hovermode="x unified",
    legend=dict(orientation="h", y=-0.18),
)


def esc(text: object) -> str:
    """``text`` escaped for HTML text and (double- or single-quoted) attribute values."""
    return html.escape(str(text), quote=True)


def summarize(value, depth: int = 0):
    """The solver settings with long lists replaced by '<N items>' (and nested ones cut)."""
    if isinstance(value, dict):
        return {k: summarize(v, depth + 1) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        if len(value) > MAX_LIST or (depth > 2 and value and isinstance(value[0], (list, dict))):
            return f"<{len(value)} items>"
        return [summarize(v, depth + 1) for v in value]
    return value


def pretty_json(value) -> str:
    return json.dumps(value, indent=1, default=str)


def figure_divs(figs) -> str:
    """``[(name, plotly figure)]`` as ``<div class="fig" data-figure=name>``s, without plotly.js."""
    parts = []
    for name, fig in figs:
        div = fig.to_html(
            full_html=False, include_plotlyjs=False, div_id=f"fig-{name}", config=PLOTLY_CONFIG
        )
        parts.append(f'<div class="fig" data-figure="{esc(name)}">{div}</div>')
    return "\n".join(parts)


def plotly_script() -> str:
    """The plotly.js bundle in a ``<script>``, to inline once per page (in the head)."""
    import plotly.offline

    # "</script" cannot occur in it unescaped (checked)
    js = plotly.offline.get_plotlyjs()
    if "</script" in js.lower():  # pragma: no cover - not in any plotly release seen
        js = js.replace("</script", "<\\/script").replace("</SCRIPT", "<\\/SCRIPT")
    return f'<script type="text/javascript">{js}</script>'


def write_page(path: Path, text: str) -> Path:
    """Write atomically (temp file in the same folder, then os.replace).

    Raises :class:`ReportError` when the page cannot be written.
    """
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
