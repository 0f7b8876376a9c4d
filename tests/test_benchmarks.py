"""The benchmark script runs (so it cannot rot) and writes its JSON."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow  # moved from the fast suite, see docs/testing.md
def test_benchmark_quick_run(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "pin.rnea" in proc.stdout and "x rnea" in proc.stdout
    data = json.loads(out.read_text())
    assert data["versions"]["pin"] and data["machine"]["python"]
    res = data["results"]
    assert res["pin.rnea"]["median_s"] > 0
    assert res["inverse_dynamics N=100 +derivatives"]["samples"] == 100
    single = data["single_sample"]
    assert single["PinnedStance.forward (ddq, grf)"]["target"] == 10.0
    assert single["PinnedStance.forward (ddq, grf)"]["ratio_to_rnea"] > 0
    assert "PinnedStance.forward (ddq, grf)" in proc.stdout
    (climb,) = data["solves"]  # --quick: the default climb once
    assert climb["success"] and 0.0 < climb["solve_median_s"] <= climb["wall_median_s"]
    rows = data["rows"]
    assert rows["F"]["calls"] == 41 and rows["F"]["nv"] == 7 and rows["F"]["median_s"] > 0
    assert "7. Rows of the default climb in F" in proc.stdout


@pytest.mark.slow
def test_rows_section_alone_merges_into_the_json_and_times_another_revision(tmp_path):
    """``--rows`` writes F and the rows under the JSON's "rows" key (``--timer thread``:
    "rows_thread") and keeps the file's other contents; ``--against REV`` times that
    revision's package in the same process."""
    out = tmp_path / "bench.json"
    out.write_text(json.dumps({"solves": ["kept"], "rows": "replaced"}))
    args = [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--rows", "--quick"]
    thread = subprocess.run(
        [*args, "--timer", "thread", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert thread.returncode == 0, thread.stderr
    assert json.loads(out.read_text())["rows_thread"]["timer"] == "thread"
    git = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True)
    if git.returncode == 0:
        args += ["--against", "HEAD"]
    proc = subprocess.run(
        [*args, "--json", str(out)], capture_output=True, text=True, timeout=300, check=False
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["solves"] == ["kept"] and data["rows_thread"]["timer"] == "thread"
    rows = data["rows"]
    assert rows["timer"] == "wall"
    assert rows["F"]["calls"] == 41 and rows["F"]["min_s"] <= rows["F"]["median_s"]
    assert set(rows["versions"]) == {"this checkout"} | ({"HEAD"} if git.returncode == 0 else set())
    for parts in rows["versions"].values():
        assert {"path_rows + Jacobian", "dynamics with derivatives", "clearance rows + Jacobian",
                "chain rule (tau, grf)", "rest of path_rows", "cost + gradient (16 nodes)"} <= set(
            parts
        )  # fmt: skip
        total = parts["path_rows + Jacobian"]
        assert total["ratio_to_F"] > 0.0 and total["min_s"] <= total["median_s"] <= total["max_s"]
    assert "path_rows + Jacobian" in proc.stdout and "target: path_rows" in proc.stdout


def test_single_sample_benchmark_writes_its_table_and_json(tmp_path):
    out = tmp_path / "single.json"
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "single_sample.py"),
            "--quick",
            "--json",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    rows = json.loads(out.read_text())["rows"]
    assert set(rows) >= {
        "pin.rnea",
        "PinnedStance.inverse (tau, grf)",
        "PinnedStance.forward (ddq, grf)",
    }
    for name, r in rows.items():
        assert name in proc.stdout and r["min_s"] <= r["median_s"] <= r["max_s"]
