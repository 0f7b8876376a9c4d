"""Mutation testing of the core modules with mutmut (issue #17). Slow: not part of CI.

mutmut (``pip install mutmut==3.8.1``) copies ``rabbit_pin/`` and the files of
``[tool.mutmut] also_copy`` (pyproject.toml) into ``mutants/``, makes every small change it knows
(operators, constants, arguments, return values) to the functions of the modules listed in
``only_mutate``, and runs the fast tests (``-m "not slow"``, without the benchmark, browser and
report tests) that reach each mutated function; a mutant *survives* when they all pass. Results
are cached in ``mutants/``: a second run only checks what is new (new tests are run against the
mutants of the functions they reach).

Usage (from the repository root)::

    python tools/mutation.py                          # every core module (hours on 2 cores)
    python tools/mutation.py stairs transition        # some of them (names below)
    python tools/mutation.py stairs --function segment_clearance
    python tools/mutation.py --report                 # the table and survivors of the last run
    python tools/mutation.py --report --survivors     # ... with each survivor's diff

Prints, per module, the mutants checked, killed, survived, without a test and timed out, and
the score killed / (checked - without a test) [%], and writes ``mutants/summary.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: Short names of the core modules and the mutmut name of each (``[tool.mutmut] only_mutate``).
MODULES = {
    "model/dynamics": "rabbit_pin.model.dynamics",
    "model/impact": "rabbit_pin.model.impact",
    "formulations/base": "rabbit_pin.formulations.base",
    "formulations/time_polynomial": "rabbit_pin.formulations.time_polynomial",
    "formulations/phase": "rabbit_pin.formulations.phase",
    "limits": "rabbit_pin.limits",
    "solution": "rabbit_pin.solution",
    "stairs": "rabbit_pin.stairs",
    "transition": "rabbit_pin.transition",
    "simulate": "rabbit_pin.simulate",
}
#: mutmut's exit codes of a mutant's test run (mutmut/stats.py).
STATUS = {1: "killed", 3: "killed", 0: "survived", 5: "no tests", 33: "no tests", 34: "skipped",
          36: "timeout", 24: "timeout", -24: "timeout", 152: "timeout", 255: "timeout",
          37: "type check", None: "not checked"}  # fmt: skip


def module_of(name: str) -> str:
    """``rabbit_pin.stairs.xǁStairsǁnosings__mutmut_3`` -> ``stairs``."""
    for short, full in sorted(MODULES.items(), key=lambda kv: -len(kv[1])):
        if name.startswith(full + "."):
            return short
    return name.split(".x", 1)[0]


def globs(modules: list[str], functions: list[str]) -> list[str]:
    out = []
    for m in modules:
        full = MODULES[m]
        if functions:
            # module-level functions are x_<name>, methods xǁ<Class>ǁ<name>
            out += [f"{full}.x_{f}__mutmut_*" for f in functions]
            out += [f"{full}.xǁ*ǁ{f}__mutmut_*" for f in functions]
        else:
            out.append(f"{full}.*")
    return out


def results() -> dict[str, int | None]:
    """Exit code of every generated mutant (None: not checked yet), from mutants/*.meta."""
    codes: dict[str, int | None] = {}
    for meta in sorted((ROOT / "mutants").rglob("*.py.meta")):
        codes.update(json.loads(meta.read_text()).get("exit_code_by_key", {}))
    return codes


def summary(codes: dict[str, int | None], modules: list[str]) -> dict:
    table = {}
    for m in modules:
        c = Counter(
            STATUS.get(code, "suspicious") for n, code in codes.items() if module_of(n) == m
        )
        checked = sum(v for k, v in c.items() if k != "not checked")
        tested = checked - c["no tests"]
        table[m] = {
            "mutants": sum(c.values()),
            "checked": checked,
            "killed": c["killed"],
            "survived": c["survived"],
            "no tests": c["no tests"],
            "timeout": c["timeout"],
            "other": checked - c["killed"] - c["survived"] - c["no tests"] - c["timeout"],
            "score": round(100.0 * (c["killed"] + c["timeout"]) / tested, 1) if tested else None,
        }
    return table


def print_table(table: dict) -> None:
    cols = ["mutants", "checked", "killed", "survived", "no tests", "timeout", "other", "score"]
    print(f"{'module':<30}" + "".join(f"{c:>10}" for c in cols))
    for m, row in table.items():
        print(f"{m:<30}" + "".join(f"{row[c] if row[c] is not None else '-':>10}" for c in cols))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("modules", nargs="*", help=f"of {', '.join(MODULES)} (default: all)")
    ap.add_argument("--function", action="append", default=[], help="only this function")
    ap.add_argument("--max-children", type=int, default=2, help="parallel test runs")
    ap.add_argument("--report", action="store_true", help="do not run: report the last run")
    ap.add_argument("--survivors", action="store_true", help="print each survivor's diff")
    args = ap.parse_args(argv)
    modules = args.modules or list(MODULES)
    unknown = [m for m in modules if m not in MODULES]
    if unknown:
        ap.error(f"unknown module(s) {unknown}; expected some of {list(MODULES)}")
    if not args.report:
        cmd = ["mutmut", "run", "--max-children", str(args.max_children)]
        subprocess.run([*cmd, *globs(modules, args.function)], cwd=ROOT, check=False)
    codes = results()
    if args.function:
        keep = tuple(f"x_{f}__" for f in args.function) + tuple(f"ǁ{f}__" for f in args.function)
        codes = {n: c for n, c in codes.items() if any(k in n for k in keep)}
    table = summary(codes, modules)
    print_table(table)
    survivors = sorted(n for n, c in codes.items() if c == 0 and module_of(n) in modules)
    print(f"\n{len(survivors)} survivors:")
    for n in survivors:
        print(" ", n)
        if args.survivors:
            diff = subprocess.run(["mutmut", "show", n], cwd=ROOT, capture_output=True, text=True)
            print("\n".join("    " + line for line in diff.stdout.splitlines()))
    out = ROOT / "mutants" / "summary.json"
    if out.parent.exists():
        out.write_text(json.dumps({"table": table, "survivors": survivors}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
