"""``rabbit-pin report``: one offline HTML page per gait, and an atlas page for a sweep."""

from __future__ import annotations

import html
import io
import os
from pathlib import Path

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.cli import main
from rabbit_pin.report import metrics_rows, write_report
from rabbit_pin.sweep import point_dir, read_rows

#: Playwright's waits [ms]: a bound against a hang, not a delay (the pages are ready in a few
#: seconds on an idle machine and took over 30 s on a loaded one).
BROWSER_TIMEOUT = 180_000

CHROMIUM = Path("/usr/bin/chromium")
REPO = Path(__file__).resolve().parent.parent
#: The paper's four figures and the solver history.
FIGURES = ("torques", "friction", "angles", "stick", "history")
BROWSER_ARGS = [
    "--no-sandbox",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--host-resolver-rules=MAP * ~NOTFOUND",
]
#: A two-point sweep that solves in a few seconds (SLSQP on a coarse grid).
SWEEP = ["--rise", "0.0:0.1:2", "--solver", "SLSQP", "--samples", "21", "--dense-factor", "2"]


#: one worker builds this module's solve under pytest -n 2 --dist loadgroup
pytestmark = pytest.mark.xdist_group("walk_dir")


@pytest.fixture(scope="module")
def walk_dir(tmp_path_factory) -> Path:
    """A solved level-ground step, with its report written by ``walk --report``."""
    d = tmp_path_factory.mktemp("walk")
    # the README's picture (RABBIT_PIN_DOCS_PNG) shows the paper's climb, a few seconds longer
    gait = "climb" if os.environ.get("RABBIT_PIN_DOCS_PNG") else "walk"
    assert main([gait, "-o", str(d), "-q", "--no-figures", "--report"]) == 0
    assert (d / "report.html").exists()
    return d


def test_page_is_self_contained_and_reports_the_solutions_own_table(walk_dir):
    page = (walk_dir / "report.html").read_text(encoding="utf-8")
    sol = rp.Solution.load(walk_dir)
    # the plotly.js bundle once, nothing fetched from anywhere
    assert page.count("plotly.js v") == 1
    assert 'src="http' not in page and "src='http" not in page and "<link" not in page
    # the Meshcat page is embedded, escaped, in the iframe's srcdoc
    assert '<iframe id="replay"' in page and "srcdoc=" in page and "MeshCat.Viewer" in page
    rows = metrics_rows(sol)
    assert rows[0][0].startswith("cost J") and rows[-1][0].startswith("iterations")
    for (name, value, limit), line in zip(rows, sol.table().splitlines()[2:], strict=True):
        # every value and limit as Solution.table() prints them, and on the page
        assert line.startswith(name) and value in line and line.rstrip().endswith(limit)
        assert html.escape(value) in page and html.escape(limit) in page
    assert html.escape(sol.message) in page
    for name in FIGURES:
        assert f'id="fig-{name}"' in page
    # each limit's violation in its units and normalized (the verdict's), side by side
    table = page.split('<table id="violations">')[1].split("</table>")[0]
    for k, v in sol.metrics["violations"].items():
        norm = sol.metrics["normalized_violations"][k]
        assert (
            f"<tr><td>{k}</td><td class='num'>{v:.3g}</td><td class='num'>{norm:.3g}</td>" in table
        )


def _aligned(rows) -> list[str]:
    w0, w1 = max(len(r[0]) for r in rows), max(len(r[1]) for r in rows)
    return [f"{a:<{w0}}  {b:<{w1}}  {c}" for a, b, c in rows]


def test_metrics_rows_are_the_cli_table_row_for_row(walk_dir):
    """The page's rows, built from the metrics and limits, aligned as Solution.table() aligns
    them, are that table's rows: also for a solution.json from before the impact metrics."""
    sol = rp.Solution.load(walk_dir)
    assert _aligned(metrics_rows(sol)) == sol.table().splitlines()[2:]
    assert len(metrics_rows(sol)) == 17  # with the three impact rows, the body's, three of energy
    for key in ("periodicity_residual", "impact_impulse", "impact_friction", "liftoff_speed"):
        sol.metrics.pop(key)
    assert _aligned(metrics_rows(sol)) == sol.table().splitlines()[2:]
    assert len(metrics_rows(sol)) == 14
    sol.metrics.pop("min_body_clearance")  # a solution.json from before the body metric
    assert _aligned(metrics_rows(sol)) == sol.table().splitlines()[2:]


def _browser(p):
    return p.chromium.launch(executable_path=str(CHROMIUM), args=BROWSER_ARGS)


def _offline(page, errors: list[str], off_disk: list[str]) -> None:
    def route(r) -> None:
        if r.request.url.startswith(("file:", "data:", "about:")):
            r.continue_()
        else:
            off_disk.append(r.request.url)
            r.abort()

    page.on("console", lambda m: m.type == "error" and errors.append(f"console: {m.text}"))
    page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
    page.route("**/*", route)


def _robot_pixels(img: np.ndarray) -> int:
    """Pixels of the left leg's orange (R high, G and B much lower): the robot is drawn."""
    r, g, b = (img[..., i].astype(float) for i in range(3))
    return int(np.sum((r > 110) & (r > 1.6 * g) & (r > 2.5 * b)))


def _playwright():
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (/usr/bin/chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("the playwright Python package is not installed")
    return sync_playwright


@pytest.mark.slow
def test_page_renders_offline_in_headless_chromium(walk_dir):
    sync_playwright = _playwright()
    from PIL import Image

    sol = rp.Solution.load(walk_dir)
    errors: list[str] = []
    off_disk: list[str] = []
    with sync_playwright() as p:
        browser = _browser(p)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            page.set_default_timeout(BROWSER_TIMEOUT)
            _offline(page, errors, off_disk)
            page.goto((walk_dir / "report.html").as_uri())
            # the metrics table: one row per row of Solution.table()
            assert page.locator("#metrics tbody tr").count() == len(metrics_rows(sol))
            assert page.locator("#verdict").get_attribute("data-success") == "true"
            # every figure is drawn by plotly (an SVG per figure), with its traces
            for name in FIGURES:
                fig = page.locator(f'.fig[data-figure="{name}"]')
                fig.locator(".main-svg").first.wait_for(timeout=BROWSER_TIMEOUT)
                assert fig.locator(".js-plotly-plot").count() == 1
                assert fig.locator(".scatterlayer .trace").count() >= 2, name
            # the 3D replay in the iframe: the animation is loaded and the canvas shows the robot
            frame = page.frame_locator("#replay")
            inner = next(f for f in page.frames if f != page.main_frame)
            inner.wait_for_function(
                "typeof viewer !== 'undefined' && viewer.animator.duration > 0",
                timeout=BROWSER_TIMEOUT,
            )
            assert inner.evaluate("viewer.animator.duration") == pytest.approx(2.5)
            frame.locator("canvas").first.wait_for(timeout=BROWSER_TIMEOUT)
            page.wait_for_timeout(500)
            img = Image.open(io.BytesIO(page.locator("#replay").screenshot())).convert("RGB")
            img = np.asarray(img)
            docs_png = os.environ.get("RABBIT_PIN_DOCS_PNG")
            if docs_png:  # the README's picture of a report: its top half
                inner.evaluate("viewer.animator.pause(); viewer.animator.seek(0.25)")
                page.wait_for_timeout(500)
                page.screenshot(
                    path=docs_png,
                    clip={"x": 0, "y": 0, "width": 1400, "height": 1500},
                    full_page=True,
                )
            # interactive: hovering shows values, a click on a legend entry hides its trace
            torques = page.locator("#fig-torques")
            torques.scroll_into_view_if_needed()
            box = torques.locator(".nsewdrag").first.bounding_box()
            page.mouse.move(box["x"] + box["width"] / 3, box["y"] + box["height"] / 2)
            page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2, steps=5)
            page.wait_for_function(  # the unified hover box lists the traces' values at t
                "document.querySelector('#fig-torques .hoverlayer').textContent.includes('u2')",
                timeout=BROWSER_TIMEOUT,
            )
            torques.locator(".legend .traces").first.click()
            page.wait_for_function(
                "document.getElementById('fig-torques').data[0].visible === 'legendonly'",
                timeout=BROWSER_TIMEOUT,
            )
        finally:
            browser.close()
    assert img.shape[0] > 100 and img.shape[1] > 100
    assert img.std() > 10.0, "blank canvas"
    assert _robot_pixels(img) > 150, "no robot on the canvas"
    assert errors == []
    assert off_disk == [], "the page asked for something that is not in the file"


def _one_line_error(capsys, *words: str) -> None:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("rabbit-pin report: error: ")
    for w in words:
        assert w in err[0]


def test_bad_directories_and_outputs_exit_1_with_one_line(tmp_path, walk_dir, capsys):
    assert main(["report", str(tmp_path / "missing")]) == 1
    _one_line_error(capsys, "missing", "no such directory")
    assert main(["report", str(tmp_path)]) == 1  # a folder without a solution
    _one_line_error(capsys, "solution.json")
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "solution.json").write_text('{"format": "something else"}')
    assert main(["report", str(bad)]) == 1
    _one_line_error(capsys, "not a rabbit_pin solution")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert main(["report", str(walk_dir), "--html", str(blocker / "report.html")]) == 1
    _one_line_error(capsys, "cannot write the report")
    with pytest.raises(rp.RabbitPinError):
        write_report(tmp_path / "missing")


@pytest.mark.slow  # moved from the fast suite, see docs/testing.md
def test_sweep_report_links_every_point_to_its_gait_page(tmp_path):
    sync_playwright = _playwright()
    d = tmp_path / "atlas"
    assert main(["sweep", *SWEEP, "-q", "--workers", "1", "-o", str(d)]) == 0
    rows = list(read_rows(d / "rows.jsonl").values())
    assert len(rows) == 2
    for r in rows:  # every point's solution is saved, small (no indent) and loadable
        sol = rp.Solution.load(d / point_dir(r))
        assert sol.problem.stairs.rise == pytest.approx(r["rise"])
        assert "solution" not in r  # the row itself stays small
    assert not list(d.glob("points/*/.*.tmp"))
    assert main(["report", str(d)]) == 0
    atlas = d / "report.html"
    pages = sorted(d.glob("points/*/report.html"))
    assert len(pages) == 2
    errors: list[str] = []
    off_disk: list[str] = []
    with sync_playwright() as p:
        browser = _browser(p)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 800})
            page.set_default_timeout(BROWSER_TIMEOUT)
            _offline(page, errors, off_disk)
            page.goto(atlas.as_uri())
            page.locator("#fig-atlas .main-svg").first.wait_for(timeout=BROWSER_TIMEOUT)
            assert page.locator("#fig-atlas .scatterlayer .point").count() == 2
            hrefs = page.eval_on_selector_all("#points a", "els => els.map(e => e.href)")
            assert sorted(hrefs) == sorted(q.as_uri() for q in pages)
            # a click on a point of the map opens its gait's page
            page.locator("#fig-atlas .scatterlayer .point").first.click(force=True)
            page.wait_for_url(
                "**/points/*/report.html", wait_until="commit", timeout=BROWSER_TIMEOUT
            )
            page.locator("#metrics tbody tr").first.wait_for(timeout=BROWSER_TIMEOUT)
            assert page.locator("#metrics tbody tr").count() > 5
            back = page.eval_on_selector("a", "e => e.href")
            assert back == atlas.as_uri()
        finally:
            browser.close()
    assert errors == []
    assert off_disk == []


def test_report_writes_where_asked(walk_dir, tmp_path, capsys):
    out = tmp_path / "elsewhere" / "gait.html"
    assert main(["report", str(walk_dir), "--html", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    assert out.stat().st_size > 1_000_000  # plotly.js and three.js inlined
    assert not list(out.parent.glob(".*.tmp"))


def test_atlas_of_points_without_readable_solutions(tmp_path):
    import json

    rows = [
        {"rise": r, "tread": 0.4, "duration": 0.5, "mu": 0.69, "success": False, "cost": 1.0}
        for r in (0.0, 0.1)
    ]
    (tmp_path / "rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    bad = tmp_path / point_dir(rows[1])
    bad.mkdir(parents=True)
    (bad / "solution.json").write_text("{not json")
    atlas = write_report(tmp_path)
    page = atlas.read_text(encoding="utf-8")
    table = page[page.index('<table id="points">') :]
    assert "(no solution saved)" in table and "unreadable solution" in table
    assert "<a href" not in table
