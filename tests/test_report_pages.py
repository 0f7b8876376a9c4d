"""The report pages' content, read from the HTML and the figures' JSON (no browser, no solve):
the solver history shows the whole solve with readable axes, a violated limit is marked in the
metrics table, a one-axis sweep's atlas has one axis and its points table is in grid order,
and ``rabbit-pin report --robot/--urdf`` reports a custom robot's run and sweep.

The solutions are the committed golden outputs (``tests/golden/*.json``), copied to a
temporary folder as ``solution.json``."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
from pathlib import Path

import pytest

import rabbit_pin as rp
from rabbit_pin.cli import main
from rabbit_pin.model.identity import robot_record
from rabbit_pin.report.atlas import atlas_figure, atlas_page
from rabbit_pin.report.gait import tables
from rabbit_pin.report.history import MIN_COST_SPAN, history_figure
from rabbit_pin.solution import metrics
from rabbit_pin.sweep import point_dir

GOLDEN = Path(__file__).resolve().parent / "golden"
URDF = Path(__file__).resolve().parent.parent / "models" / "rabbit.urdf"


def _golden(name: str, tmp_path: Path) -> rp.Solution:
    d = tmp_path / name
    d.mkdir()
    shutil.copy(GOLDEN / f"{name}.json", d / "solution.json")
    return rp.Solution.load(d)


def _traces(fig) -> list[dict]:
    return fig.to_plotly_json()["data"]


def _row(trace: dict) -> int:
    return 2 if trace.get("yaxis") == "y2" else 1


# --- the solver history ------------------------------------------------------------------------


def test_history_shows_every_start_then_the_certificate(tmp_path):
    """The climb: both starts' ends at their own iteration counts (start 0 chosen), then the
    certificate's iterations from the chosen start's end on, up to the solution's count."""
    sol = _golden("climb", tmp_path)
    first, second = (s["iterations"] for s in sol.solver["starts"])
    data = _traces(history_figure(sol))
    starts = {t["name"]: t for t in data if "start" in t["name"] and _row(t) == 1}
    assert list(starts["chosen start"]["x"]) == [first]
    assert list(starts["starts: feasible"]["x"]) == [second]
    cert = next(t for t in data if t["name"] == "certificate 0" and _row(t) == 1)
    assert list(cert["x"]) == list(range(first + 1, sol.iterations + 1))
    assert cert["x"][-1] == sol.iterations
    assert list(cert["y"]) == [h["cost"] for h in sol.history]


def test_history_marks_an_infeasible_start_and_the_chosen_one(tmp_path):
    """The calibration: start 0 ends infeasible (an x marker), start 1 is chosen and its
    certificate follows it."""
    sol = _golden("calibration", tmp_path)
    bad_start, good_start = sol.solver["starts"]
    assert not bad_start["feasible"] and good_start["feasible"]
    data = _traces(history_figure(sol))
    bad = next(t for t in data if t["name"] == "starts: not feasible" and _row(t) == 1)
    chosen = next(t for t in data if t["name"] == "chosen start" and _row(t) == 1)
    assert bad["marker"]["symbol"] == "x" and list(bad["x"]) == [bad_start["iterations"]]
    assert list(chosen["x"]) == [good_start["iterations"]]
    assert chosen["y"][0] == pytest.approx(good_start["cost"])
    cert = next(t for t in data if t["name"] == "certificate 0" and _row(t) == 1)
    assert list(cert["x"]) == list(range(good_start["iterations"] + 1, sol.iterations + 1))


def test_history_of_rounds_runs_on_one_axis(tmp_path):
    """Three rounds (no multi-start): iterations 1..N in a row, each round ending with its
    dense-grid check at the round's cumulative iteration count."""
    sol = _golden("rounds", tmp_path)
    data = _traces(history_figure(sol))
    xs = [x for t in data if _row(t) == 1 and t["name"].startswith("round") for x in t["x"]]
    assert xs == list(range(1, sol.iterations + 1))
    checks = [t for t in data if t["name"].startswith("dense-grid check")]
    ends = [int(t["x"][0]) for t in checks]
    counts = [r["iterations"] for r in sol.solver["rounds"]]
    assert len(counts) == 3
    assert ends == [sum(counts[: k + 1]) for k in range(3)]
    assert ends[-1] == sol.iterations


@pytest.mark.parametrize("name", ["climb", "calibration", "exact", "rounds", "periodic"])
def test_history_axes_are_readable(name, tmp_path):
    """The cost axis spans at least MIN_COST_SPAN of the cost with ticks of at most 6
    significant digits (not 1e-9 with twelve-digit labels); the violation axis is log with
    only finite positive values in it (zeros drawn at a floor), or has none."""
    fig = history_figure(_golden(name, tmp_path))
    layout = fig.to_plotly_json()["layout"]
    cost = layout["yaxis"]
    if cost.get("type") == "linear":
        lo, hi = cost["range"]
        assert hi - lo >= MIN_COST_SPAN * max(abs(lo), abs(hi)) * 0.999
        digits = re.fullmatch(r"\.(\d+)~?g", cost["tickformat"])
        assert digits and int(digits.group(1)) <= 6
    else:
        assert cost["type"] == "log"
    viol = layout["yaxis2"]
    assert viol["type"] == "log"
    ys = [y for t in fig.to_plotly_json()["data"] if _row(t) == 2 for y in t["y"]]
    assert ys, "the violation subplot is empty"
    assert all(y is not None and math.isfinite(y) and y > 0 for y in ys), ys


def test_history_of_a_seeded_solve_names_the_seeds_starts(tmp_path):
    """The exact step's starts are its seed's (the time-polynomial solve): named so."""
    data = _traces(history_figure(_golden("exact", tmp_path)))
    names = {t["name"] for t in data if _row(t) == 1}
    assert "the seed's chosen start" in names
    assert {"round 0", "round 1"} <= names


# --- violated metrics --------------------------------------------------------------------------


def _failed_walk(tmp_path) -> rp.Solution:
    """The golden level walk judged against a 50 N m torque limit (it needs 51.3): the metrics
    recomputed from its samples, so the torque row is violated by 1.3 N m."""
    sol = _golden("walk", tmp_path)
    problem = sol.problem.with_(limits=dataclasses.replace(sol.problem.limits, torque=50.0))
    met = metrics(rp.load_rabbit(), problem, sol.t, sol.q, sol.dq, sol.ddq)
    return dataclasses.replace(sol, problem=problem, metrics=met, success=False)


def _metric_rows(html: str) -> dict[str, str]:
    """Each metrics row's name -> its <tr ...> opening tag and check cell."""
    out = {}
    for tr in re.findall(r"<tr[^>]*>.*?</tr>", html):
        name = re.search(r"<td>(.*?)</td>", tr).group(1)
        out[name] = tr
    return out


def test_violated_limit_is_marked_in_the_metrics_table(tmp_path):
    sol = _failed_walk(tmp_path)
    violation = sol.metrics["violations"]["torque"]
    assert violation == pytest.approx(1.3, abs=0.1)
    rows, _, vrows = tables(sol)
    by_name = _metric_rows(rows)
    torque = by_name["max |u| per joint [N m]"]
    assert torque.startswith("<tr class='violated' data-limit='torque'>")
    assert f"violated by {violation:.3g}" in torque
    assert by_name["max violation (normalized)"].startswith("<tr class='violated'")
    assert "violated: torque" in by_name["max violation (normalized)"]
    for name in ("max |dq| [rad/s]", "min Fz [N]", "max |tau_v| [N m]", "min clearance [m]"):
        assert by_name[name].startswith("<tr class='met'"), name
    assert "<tr class='violated'><td>torque</td>" in vrows
    assert vrows.count("violated") == 1


def test_a_feasible_solution_marks_nothing_violated(tmp_path):
    rows, _, vrows = tables(_golden("walk", tmp_path))
    assert "violated" not in rows and "violated" not in vrows
    # every row with a limit checked; the impact rows are not required of a walk
    assert rows.count("<tr class='met'") == 8
    assert "<tr><td>periodicity" in rows


# --- the atlas page ----------------------------------------------------------------------------


def _row_of(rise, duration=0.5, ok=True, cost=500.0):
    return {"rise": rise, "tread": 0.4, "duration": duration, "mu": 0.69, "success": ok,
            "cost": cost, "message": "m"}  # fmt: skip


def test_one_axis_atlas_plots_cost_over_that_axis():
    """A sweep over the rise alone: the map is the cost against the rise (no second axis),
    the points in grid order (the rows arrive 0.2 before 0.1)."""
    rows = [_row_of(0.2, cost=495.0), _row_of(0.1, cost=394.0), _row_of(0.15, ok=False)]
    fig = atlas_figure(rows, {0: "a.html", 1: "b.html"}).to_plotly_json()
    assert fig["layout"]["xaxis"]["title"]["text"] == "rise"
    assert fig["layout"]["yaxis"]["title"]["text"].startswith("cost J")
    ok = next(t for t in fig["data"] if t["name"].startswith("feasible"))
    assert list(ok["x"]) == [0.1, 0.2] and list(ok["y"]) == [394.0, 495.0]
    assert list(ok["customdata"]) == ["b.html", "a.html"]
    bad = next(t for t in fig["data"] if t["name"] == "no feasible optimum")
    assert list(bad["x"]) == [0.15] and list(bad["y"]) == [500.0]


def test_two_axis_atlas_keeps_its_map():
    rows = [_row_of(r, d, cost=r + d) for r in (0.1, 0.2) for d in (0.5, 0.4)]
    fig = atlas_figure(rows, {}).to_plotly_json()
    assert fig["layout"]["yaxis"]["title"]["text"] == "duration"
    (trace,) = fig["data"]
    assert sorted(zip(trace["x"], trace["y"], strict=True)) == [(0.1, 0.4), (0.1, 0.5),
                                                                (0.2, 0.4), (0.2, 0.5)]  # fmt: skip


def test_points_table_is_in_grid_order():
    rows = [_row_of(0.2, 0.5), _row_of(0.1, 0.6), _row_of(0.1, 0.5), _row_of(0.025, 0.8)]
    page = atlas_page(rows, {0: "p0.html", 2: "p2.html"}, "atlas")
    table = page[page.index('<table id="points">') :]
    order = [float(m) for m in re.findall(r"<tr><td class='num'>([\d.]+)</td>", table)]
    assert order == [0.025, 0.1, 0.1, 0.2]
    durations = re.findall(r"<tr>(?:<td class='num'>[^<]*</td>){2}<td class='num'>([\d.]+)<", table)
    assert durations == ["0.8", "0.5", "0.6", "0.5"]
    # each link stays with its own point
    assert table.index("p2.html") < table.index("p0.html")


# --- report --robot ----------------------------------------------------------------------------


def _custom_robot(tmp_path: Path) -> Path:
    """RABBIT's URDF under another name: a robot that cannot be loaded by name."""
    urdf = tmp_path / "rabbit2.urdf"
    text = URDF.read_text()
    urdf.write_text(re.sub(r'<robot name="[^"]*"', '<robot name="rabbit2"', text, count=1))
    assert rp.load_biped(str(urdf)).model.name == "rabbit2"
    return urdf


def _custom_solution(folder: Path, urdf: Path, name: str = "walk") -> Path:
    """The golden ``name`` solution as if solved for the robot of ``urdf`` (its name and its
    model record: the same physics under another name)."""
    folder.mkdir(parents=True)
    data = json.loads((GOLDEN / f"{name}.json").read_text())
    data["robot"] = "rabbit2"
    data["robot_model"] = robot_record(rp.load_biped(str(urdf)))
    (folder / "solution.json").write_text(json.dumps(data))
    return folder


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


def test_report_of_a_custom_robot_run_needs_and_takes_its_robot(tmp_path, capsys):
    """The run's robot is the one its solution records: built from that URDF while it is
    there; once it is gone, refused in one line (not the built-in RABBIT of the same physics
    under another name), until the user passes the URDF."""
    urdf = _custom_robot(tmp_path)
    d = _custom_solution(tmp_path / "run", urdf)
    assert main(["report", str(d)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {d / 'report.html'}"
    (d / "report.html").unlink()
    moved = urdf.rename(tmp_path / "elsewhere.urdf")
    assert main(["report", str(d)]) == 1
    line = _one_line(capsys)
    assert line.startswith("rabbit-pin report: error: ") and "'rabbit2'" in line
    assert "--robot" in line
    assert not (d / "report.html").exists()
    assert main(["report", str(d), "--urdf", str(moved), "--robot", str(moved)]) == 1
    assert "--urdf" in _one_line(capsys)
    assert main(["report", str(d), "--urdf", str(moved)]) == 0
    assert capsys.readouterr().out.strip() == f"wrote {d / 'report.html'}"
    page = (d / "report.html").read_text(encoding="utf-8")
    assert "<title>rabbit_pin rabbit2: rise 0 m" in page


def test_report_of_a_custom_robot_sweep_takes_its_robot(tmp_path, capsys):
    urdf = _custom_robot(tmp_path)
    d = tmp_path / "atlas"
    row = {**_row_of(0.0), "cost": 571.84}
    _custom_solution(d / point_dir(row), urdf)
    (d / "rows.jsonl").write_text(json.dumps(row) + "\n")
    moved = urdf.rename(tmp_path / "elsewhere.urdf")
    assert main(["report", str(d)]) == 1
    assert "'rabbit2'" in _one_line(capsys)
    assert main(["report", str(d), "--robot", str(moved)]) == 0
    assert (d / point_dir(row) / "report.html").exists()
    atlas = (d / "report.html").read_text(encoding="utf-8")
    assert f'href="{point_dir(row)}/report.html"' in atlas


# --- the metrics table's tau_v limit -----------------------------------------------------------


@pytest.mark.parametrize(
    "name,limit", [("climb", "<= 1"), ("periodic", "<= 1"), ("exact", "<= 1e-06")]
)
def test_tau_v_row_names_the_real_bound(name, limit, tmp_path):
    """The tau_v row's limit is the bound the verdict checks: Limits.tau_v at the samples
    (1 N m by default), EXACT_TAU_V_TOL in the exact mode; not '~0'."""
    sol = _golden(name, tmp_path)
    (row,) = [r for r in sol.table_rows() if r[0].startswith("max |tau_v|")]
    assert row[2] == limit
    assert f"<td class='num'>{limit.replace('<', '&lt;')}</td>" in tables(sol)[0]
