"""Golden outputs of the README's commands: write them, or compare a run against them strictly.

    python tools/golden.py --update [NAME ...]   # solve and overwrite tests/golden/NAME.json
    python tools/golden.py --strict [NAME ...]   # solve and compare to the last digit
    python tools/golden.py --update --golden DIR  # a baseline of this machine, elsewhere

The committed files were written on one machine; on another, last digits differ before any
change. To restructure on a new machine, write a baseline of the unchanged code first
(``--update --golden /tmp/baseline``) and compare against it (``--strict --golden ...``).

The strict comparison (cost, every metric, iterations, evaluations, the round and start
records, the trajectory arrays; wall times and other timings excluded) is for restructuring on
one machine: optimizer paths differ between CPUs, so the committed test
(``tests/test_golden.py``) compares success, the limits met and the cost within a tolerance.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

GOLDEN = Path(__file__).resolve().parent.parent / "tests" / "golden"

#: name -> rabbit-pin arguments (without --output); the README's commands.
COMMANDS = {
    "climb": ["climb"],
    "descend": ["descend"],
    "walk": ["walk"],
    "periodic": ["climb", "--periodic", "--hip-back", "0.4", "--degree", "6", "--solver", "SLSQP"],
    "exact": ["climb", "--exact", "--hip-back", "0.4", "--degree", "6", "--solver", "SLSQP"],
    "calibration": ["climb", "--clearance-ramp", "0.025", "--dense-factor", "1"],
    "calibration_dense": ["climb", "--clearance-ramp", "0.025"],
    "single_start": ["climb", "--starts", "1"],
    "rounds": ["climb", "--starts", "1", "--no-sqp-first"],
}

#: Keys whose values are timings or depend on them (differ from run to run): whether the
#: certificate ran while the other starts solved depends on which start ends first.
TIMING_KEYS = {"wall_time", "time", "initial_guess_time", "certified_early"}
#: The robot record holds its URDF's path on this machine (the golden files predate it).
MACHINE_KEYS = {"robot_model"}


def run(name: str, directory: Path) -> dict:
    from rabbit_pin.cli import main

    out = directory / name
    code = main([*COMMANDS[name], "--output", str(out), "--quiet", "--no-figures"])
    data = json.loads((out / "solution.json").read_text())
    data["exit_code"] = code
    return data


def strip_timings(x):
    if isinstance(x, dict):
        return {k: strip_timings(v) for k, v in x.items() if k not in TIMING_KEYS | MACHINE_KEYS}
    if isinstance(x, list):
        return [strip_timings(v) for v in x]
    return x


def differences(a, b, where: str = "") -> list[str]:
    """Every place where a and b differ (exactly), as 'path: a != b'."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{where}/{k}: only in {'new' if k in a else 'golden'}")
            else:
                out += differences(a[k], b[k], f"{where}/{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: length {len(a)} != {len(b)}"]
        out = []
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            out += differences(x, y, f"{where}[{i}]")
            if len(out) > 20:
                break
        return out
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--update", action="store_true", help="overwrite the golden files")
    mode.add_argument("--strict", action="store_true", help="compare to the last digit")
    ap.add_argument("names", nargs="*", default=list(COMMANDS), help=f"of {list(COMMANDS)}")
    ap.add_argument("--golden", type=Path, default=GOLDEN, help=f"the files' folder ({GOLDEN})")
    args = ap.parse_args(argv)
    golden = args.golden
    bad = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.names:
            data = run(name, Path(tmp))
            path = golden / f"{name}.json"
            if args.update:
                golden.mkdir(parents=True, exist_ok=True)
                path.write_text(json.dumps(data, indent=1))
                print(f"{name}: wrote {path} (cost {data['cost']:.6f}, exit {data['exit_code']})")
                continue
            diff = differences(strip_timings(data), strip_timings(json.loads(path.read_text())))
            bad += bool(diff)
            print(f"{name}: {'IDENTICAL' if not diff else f'{len(diff)} differences'}")
            for d in diff[:20]:
                print("   ", d)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
