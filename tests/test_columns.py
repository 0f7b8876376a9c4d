"""Every column of what the package writes or prints, against its definition (issue #30): the
sweep's atlas.csv and rows.jsonl against each point's saved solution and the torques of its
samples (a label swapped with its neighbour's fails by name), the per-step tables of both
engines against the step reports they print, and the solution's table against its metrics."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

import rabbit_pin as rp
from rabbit_pin.cli import main
from rabbit_pin.sweep import AXES, RUN_COLUMNS
from rabbit_pin.sweep.atlas import table_columns
from rabbit_pin.sweep.grid import point_dir
from rabbit_pin.sweep.point import METRIC_COLUMNS

GOLDEN = Path(__file__).resolve().parent / "golden"
#: CONVENTIONS: u = (tau2, tau3, tau4, tau5) = stance knee, stance hip, -(swing hip), swing knee.
U_JOINTS = {"stance_knee": 0, "stance_hip": 1, "swing_hip": 2, "swing_knee": 3}


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """A two-point sweep (two rises at the paper's T), solved once: its directory."""
    out = tmp_path_factory.mktemp("sweep") / "s"
    argv = ["sweep", "--rise", "0.15:0.2:2", "--solver", "SLSQP", "--workers", "1"]
    assert main([*argv, "-o", str(out), "--quiet"]) == 0
    return out


def test_every_atlas_column_is_its_definition(sweep):
    """Each row of atlas.csv: the grid point is the saved problem's stairs, duration and
    friction; success, status, message, cost and iterations are the saved solution's; every
    metric column is the metric of its name; each max |u| column is the largest |u| of its
    joint over the saved samples (CONVENTIONS' order of u)."""
    with open(sweep / "atlas.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    assert len(table) == 2
    assert list(table[0]) == table_columns()
    rows = {round(float(r["rise"]), 9): r for r in map(json.loads, open(sweep / "rows.jsonl"))}
    for row in table:
        sol = rp.Solution.load(sweep / point_dir({a: float(row[a]) for a in AXES}))
        p = sol.problem
        want = {
            "rise": p.stairs.rise,
            "tread": p.stairs.tread,
            "duration": p.duration,
            "mu": p.limits.mu,
            "cost": sol.cost,
            "status": sol.status,
            "iterations": sol.iterations,
            # a metric the robot cannot have (the electrical ones, without motors) is NaN
            **{k: sol.metrics.get(k, math.nan) for k in METRIC_COLUMNS},
            **{f"max_abs_u_{j}": float(np.abs(sol.u[:, i]).max()) for j, i in U_JOINTS.items()},
        }
        for key, value in want.items():
            assert float(row[key]) == pytest.approx(value, rel=1e-12, abs=1e-15, nan_ok=True), key
        assert row["success"] == str(sol.success) and row["message"] == sol.message
        assert sol.success and row["start"] in ("default", "warm")
        # rows.jsonl holds the same row, with numbers as numbers
        jrow = rows[round(p.stairs.rise, 9)]
        for key in table_columns():
            if key in RUN_COLUMNS or key in ("message", "start", "success"):
                continue
            assert float(row[key]) == pytest.approx(float(jrow[key]), rel=1e-15, nan_ok=True), key


# ---------------------------------------------------------------------- printed tables
def _table(text: str, header_cols: list[str]) -> list[dict[str, str]]:
    """Rows of a fixed-width table printed under a header holding ``header_cols`` in order:
    each value is the text under its label's span (from the end of the previous label)."""
    lines = text.splitlines()
    h = next(i for i, ln in enumerate(lines) if all(c in ln for c in header_cols))
    head = lines[h]
    ends = [head.index(c) + len(c) for c in header_cols]
    starts = [0, *ends[:-1]]
    out = []
    for ln in lines[h + 1 :]:
        if not re.match(r"^\s*\d+\s", ln):
            break
        out.append({c: ln[a:b].strip() for c, a, b in zip(header_cols, starts, ends, strict=True)})
    return out


def test_the_mujoco_step_table_shows_each_field_under_its_label():
    """:func:`step_table` of reports whose every field is a different number: each column
    holds its own field (mm columns in mm, the saturated share in %)."""
    from rabbit_pin.mujoco import MujocoStepReport, step_table

    r = MujocoStepReport(
        step=3,
        stance="left",
        touchdown=True,
        ending="touchdown",
        duration=0.4871,
        landing_offset=[0.0021, -0.0032],
        max_friction=0.437,
        min_fz=123.4,
        impact_friction=0.219,
        impact_slide=0.00071,
        stance_slide=0.00123,
        stance_sink=0.00045,
        min_clearance=0.0312,
        scuffs=2,
        saturated_fraction=0.057,
    )
    cols = ["step", "ok", "ending", "T [s]", "land dx,dz [mm]", "mu req", "min Fz", "imp mu"]
    cols += ["skid mm", "slide mm", "sink mm", "clear", "scuff", "sat %"]
    (row,) = _table(step_table([r]), cols)
    assert row["step"] == "3" and row["ok"] == "no" and row["ending"] == "touchdown"
    numbers = {
        "T [s]": r.duration,
        "mu req": r.max_friction,
        "min Fz": r.min_fz,
        "imp mu": r.impact_friction,
        "skid mm": 1e3 * r.impact_slide,
        "slide mm": 1e3 * r.stance_slide,
        "sink mm": 1e3 * r.stance_sink,
        "clear": r.min_clearance,
        "scuff": r.scuffs,
        "sat %": 100 * r.saturated_fraction,
    }
    for label, value in numbers.items():
        shown = float(row[label])
        assert math.isclose(shown, value, abs_tol=0.51 * 10 ** -_decimals(row[label])), label
    dx, dz = (float(v) for v in row["land dx,dz [mm]"].split(","))
    assert (dx, dz) == pytest.approx((2.1, -3.2), abs=0.051)


def _decimals(text: str) -> int:
    return len(text.split(".")[1]) if "." in text else 0


def test_the_rigid_step_table_shows_each_field_under_its_label(tmp_path, capsys):
    """``rabbit-pin simulate DIR --stairs 1`` on the golden climb: each column of the
    printed step table is the field of simulation.json it is labelled with."""
    rp.Solution.load(GOLDEN / "climb.json").save(tmp_path)
    assert main(["simulate", str(tmp_path), "--stairs", "1", "--no-poincare", "-q"]) in (0, 2)
    text = capsys.readouterr().out
    cols = ["step", "ok", "t_td [s]", "x_td, z_td [m]", "|y| max", "|u| max", "mu req"]
    cols += ["clear [m]", "imp mu", "lift [m/s]"]
    (row,) = _table(text, cols)
    (step,) = json.loads((tmp_path / "simulation.json").read_text())["steps"]
    fields = {
        "t_td [s]": "touchdown_time",
        "|y| max": "max_tracking_error",
        "|u| max": "max_torque",
        "mu req": "max_friction",
        "clear [m]": "min_clearance",
        "imp mu": "impact_friction",
        "lift [m/s]": "liftoff_speed",
    }
    for label, name in fields.items():
        shown = row[label]
        tol = 0.51 * 10 ** -_decimals(shown.split("e")[0])
        value = float(shown)
        if "e" in shown:
            assert value == pytest.approx(step[name], rel=tol * 10), label
        else:
            assert value == pytest.approx(step[name], abs=tol), label
    x, z = (float(v) for v in row["x_td, z_td [m]"].split(","))
    assert (x, z) == pytest.approx(step["touchdown_position"], abs=5.1e-5)
    assert row["ok"] == ("yes" if step["ok"] else "no")


def test_the_solution_table_shows_each_metric_beside_its_label():
    """:meth:`Solution.table_rows` of a solution whose every metric is a different number:
    each row holds the metric its label names."""
    sol = rp.Solution.load(GOLDEN / "periodic.json")
    m = dict(sol.metrics)
    m.update(
        max_abs_u=[11.1, 22.2, 33.3, 44.4],
        max_abs_dq=5.551,
        max_friction=0.4321,
        min_fz=87.65,
        max_abs_tau_v=0.123,
        min_clearance=0.0345,
        min_body_clearance=0.0456,
        boundary_error=1.5e-7,
        periodicity_residual=2.5e-6,
        impact_impulse=[-3.21, 7.65],
        impact_friction=0.4196,
        liftoff_speed=0.345,
        max_violation=3.5e-8,
    )
    rows = {label: value for label, value, _ in dataclasses.replace(sol, metrics=m).table_rows()}
    assert rows["max |u| per joint [N m]"] == "11.1 22.2 33.3 44.4"
    assert rows["max |dq| [rad/s]"] == "5.551"
    assert rows["max friction |Fx|/Fz"] == "0.4321"
    assert rows["min Fz [N]"] == "87.65"
    assert rows["max |tau_v| [N m]"] == "0.123"
    assert rows["min clearance [m]"] == "0.0345"
    assert rows["min body clearance [m] (segment)"].startswith("0.0456 (")
    assert rows["boundary error [rad]"] == "1.50e-07"
    assert rows["periodicity |dq(0) - dq+| [rad/s]"] == "2.50e-06"
    assert rows["impact impulse Fx, Fz [N s]; |Fx|/Fz"] == "-3.21, 7.65; 0.420"
    assert rows["old stance foot lift-off speed [m/s]"] == "0.345"
    assert rows["max violation (normalized)"] == "3.50e-08"
