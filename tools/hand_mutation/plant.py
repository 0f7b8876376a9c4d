"""Plant one hand-written mutant of ``mutants.py``, run tests against it, record, revert.

    python tools/hand_mutation/plant.py ID [TEST ...] [--full] [--root DIR] [--out FILE]

The mutant's ``old`` string (it must occur exactly once) is replaced by ``new`` in a clean git
checkout ``--root`` (default: this repository; refused if its ``rabbit_pin/`` has uncommitted
changes), the mutant's own tests (or the TESTs given, or with ``--full`` the whole fast suite)
run with that checkout first on ``PYTHONPATH``, one JSON line (caught = the tests failed) is
appended to ``--out``, and the file is restored with ``git checkout``. Issue #30's pass:
docs/testing.md.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mutants import MUTANTS  # noqa: E402

DESELECT = [
    "--deselect",
    "tests/test_hostile_inputs.py::test_ctrl_c_during_a_multi_start_is_one_line",
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("id")
    ap.add_argument("tests", nargs="*")
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--root", default=str(Path(__file__).resolve().parents[2]))
    ap.add_argument("--out", default="/tmp/rabbit_pin_mutants.jsonl")
    a = ap.parse_args()
    m = next((x for x in MUTANTS if x["id"] == a.id), None)
    if m is None:
        raise SystemExit(f"no mutant {a.id!r} in mutants.py")
    root = a.root
    dirty = subprocess.run(["git", "status", "--porcelain", "rabbit_pin"], cwd=root,
                           capture_output=True, text=True, check=True).stdout  # fmt: skip
    if dirty.strip():
        raise SystemExit(f"{root}: rabbit_pin/ has uncommitted changes:\n{dirty}")
    path = Path(root, m["file"])
    src = path.read_text()
    if src.count(m["old"]) != 1:
        raise SystemExit(
            f"{a.id}: its old string occurs {src.count(m['old'])} times in {m['file']}"
        )
    line = src[: src.index(m["old"])].count("\n") + 1
    path.write_text(src.replace(m["old"], m["new"]))
    try:
        if a.full:
            args = ["-m", "not slow", "-n", "2", "--dist", "loadgroup"]
        else:
            args = ["-m", "not slow", *(a.tests or m["tests"])]
        cmd = [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-x",
            "-p",
            "no:cacheprovider",
            *args,
            *DESELECT,
        ]
        t0 = time.time()
        r = subprocess.run(cmd, cwd=root, env=dict(os.environ, PYTHONPATH=root),
                           capture_output=True, text=True)  # fmt: skip
        out = (r.stdout + r.stderr).strip().splitlines()
        failed = [
            s.split(" - ")[0].split(" ", 1)[1] for s in out if s.startswith(("FAILED ", "ERROR "))
        ]
        rec = {"id": a.id, "file": m["file"], "line": line, "what": m["what"],
               "tests": "fast suite" if a.full else " ".join(a.tests or m["tests"]),
               "caught": r.returncode != 0, "failed": failed, "tail": out[-1] if out else "",
               "seconds": round(time.time() - t0, 1)}  # fmt: skip
        with open(a.out, "a") as fh:
            fh.write(json.dumps(rec) + "\n")
        print(json.dumps(rec))
    finally:
        subprocess.run(["git", "checkout", "--", m["file"]], cwd=root, check=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
