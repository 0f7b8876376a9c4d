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
