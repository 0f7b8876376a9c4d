"""The benchmark script runs (so it cannot rot) and writes its JSON."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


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
