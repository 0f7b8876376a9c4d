"""Mutation testing of the core modules with mutmut (issue #17). Slow: not part of CI.

mutmut (``pip install mutmut==3.8.1``) copies the package into ``mutants/``, makes every small
change it knows (operators, constants, arguments, return values) to the functions of the module
under test, and runs the tests that reach each mutated function (it learns which from a first,
traced run of the selection); a mutant *survives* when they all pass. Most of the suite's time
goes to tests that have nothing to do with a given module, so each module runs on its own,
in a scratch root ``.mutation/<module>/`` (a copy of the package, the models, the tests and a
``pyproject.toml`` whose ``[tool.mutmut]`` mutates only that module and selects only the test
files of :data:`MODULES`), with the fast tests (``-m "not slow"``). Results are cached in
``.mutation/<module>/mutants/``: a second run copies the current tests and sources in again and
only checks what is new (new tests are run against the mutants of the functions they reach);
``--rerun-survivors`` checks the last run's survivors again (after tests were added).

Usage (from the repository root)::

    python tools/mutation.py model/dynamics limits    # some modules (names below)
    python tools/mutation.py                          # every core module (hours on one core)
    python tools/mutation.py stairs --function segment_clearance
    python tools/mutation.py limits --rerun-survivors # the survivors again, with today's tests
    python tools/mutation.py --report limits          # the table and survivors of the last run
    python tools/mutation.py --report --survivors     # ... with each survivor's diff

Prints, per module, the mutants checked, killed, survived, without a test and timed out, and
the score killed / (checked - without a test) [%], and writes ``.mutation/summary.json``.
"""

from __future__ import annotations

import argparse
import ast
import difflib
import json
import os
import re
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SCRATCH = ROOT / ".mutation"
#: Each core module: its file and the test files that exercise it (the fast ones of these run
#: against its mutants).
MODULES = {
    "model/dynamics": (
        "rabbit_pin/model/dynamics.py",
        ["tests/test_model_dynamics.py", "tests/test_pinned.py"],
    ),
    "model/impact": (
        "rabbit_pin/model/impact.py",
        ["tests/test_model_impact.py", "tests/test_transition.py"],
    ),
    "formulations/base": (
        "rabbit_pin/formulations/base.py",
        [
            "tests/test_formulations_time_polynomial.py",
            "tests/test_formulations_phase.py",
            "tests/test_limits.py",
        ],
    ),
    "formulations/time_polynomial": (
        "rabbit_pin/formulations/time_polynomial.py",
        ["tests/test_formulations_time_polynomial.py"],
    ),
    "formulations/phase": (
        "rabbit_pin/formulations/phase.py",
        ["tests/test_formulations_phase.py"],
    ),
    "limits": (
        "rabbit_pin/limits.py",
        [
            "tests/test_limits.py",
            "tests/test_formulations_time_polynomial.py",
            "tests/test_body_clearance.py",
        ],
    ),
    "solution": ("rabbit_pin/solution.py", ["tests/test_solution.py"]),
    "stairs": ("rabbit_pin/stairs.py", ["tests/test_stairs.py", "tests/test_body_clearance.py"]),
    "transition": (
        "rabbit_pin/transition.py",
        ["tests/test_transition.py", "tests/test_solution.py"],
    ),
    "simulate/rigid": (
        "rabbit_pin/simulate/rigid.py",
        ["tests/test_simulate.py", "tests/test_unilateral.py", "tests/test_body_clearance.py"],
    ),
}
#: Seconds a survivor's recheck may take (then it counts as a timeout, i.e. killed).
RECHECK_TIMEOUT = 600
#: What the scratch root holds besides pyproject.toml.
COPIED = ["rabbit_pin", "models", "tests"]
#: mutmut's exit codes of a mutant's test run (mutmut/stats.py).
STATUS = {1: "killed", 3: "killed", 0: "survived", 5: "no tests", 33: "no tests", 34: "skipped",
          36: "timeout", 24: "timeout", -24: "timeout", 152: "timeout", 255: "timeout",
          37: "type check", None: "not checked"}  # fmt: skip


def slug(module: str) -> str:
    """``model/dynamics`` -> ``model-dynamics`` (the scratch root's name)."""
    return module.replace("/", "-")


def mutmut_name(module: str) -> str:
    """``model/dynamics`` -> ``rabbit_pin.model.dynamics`` (mutmut's prefix of its mutants)."""
    return MODULES[module][0].removesuffix(".py").replace("/", ".")


def mutmut_section(module: str) -> str:
    """The ``[tool.mutmut]`` of a module's scratch root."""
    path, tests = MODULES[module]
    lines = [
        "[tool.mutmut]",
        'source_paths = ["rabbit_pin"]',
        f'only_mutate = ["{path}"]',
        'also_copy = ["models", "tests"]',
        'pytest_add_cli_args = ["-m", "not slow", "-p", "no:cacheprovider", "-x", "-q"]',
        f"pytest_add_cli_args_test_selection = {json.dumps(tests)}",
        "use_git_change_detection = false",
    ]
    return "\n".join(lines) + "\n"


def prepare(module: str) -> Path:
    """Copy the package, models and tests into the module's scratch root (keeping mtimes, so
    mutmut sees what changed) and write its pyproject.toml."""
    root = SCRATCH / slug(module)
    root.mkdir(parents=True, exist_ok=True)
    for name in COPIED:
        shutil.copytree(ROOT / name, root / name, dirs_exist_ok=True,
                        ignore=shutil.ignore_patterns("__pycache__"))  # fmt: skip
    text = without_table((ROOT / "pyproject.toml").read_text(), "tool.mutmut")
    (root / "pyproject.toml").write_text(text.rstrip() + "\n\n" + mutmut_section(module))
    return root


def without_table(text: str, table: str) -> str:
    """A TOML text without one of its tables (from its header to the next header)."""
    out, skipping = [], False
    for line in text.splitlines(keepends=True):
        if re.match(r"\[[A-Za-z\[]", line):
            skipping = line.strip() == f"[{table}]"
        if not skipping:
            out.append(line)
    return "".join(out)


def globs(module: str, functions: list[str]) -> list[str]:
    full = mutmut_name(module)
    if not functions:
        return [f"{full}.*"]
    # module-level functions are x_<name>, methods xǁ<Class>ǁ<name>
    return [f"{full}.x_{f}__mutmut_*" for f in functions] + [
        f"{full}.xǁ*ǁ{f}__mutmut_*" for f in functions
    ]


def results(module: str) -> dict[str, int | None]:
    """Exit code of every generated mutant of a module (None: not checked yet)."""
    codes: dict[str, int | None] = {}
    for meta in sorted((SCRATCH / slug(module) / "mutants").rglob("*.py.meta")):
        codes.update(json.loads(meta.read_text()).get("exit_code_by_key", {}))
    prefix = mutmut_name(module) + "."
    codes = {n: c for n, c in codes.items() if n.startswith(prefix)}
    again = SCRATCH / slug(module) / "recheck.json"
    if again.exists():  # survivors run again on the whole selection: their last exit code
        codes.update({n: c for n, c in json.loads(again.read_text()).items() if n in codes})
    return codes


def score_row(codes: dict[str, int | None]) -> dict:
    c = Counter(STATUS.get(code, "suspicious") for code in codes.values())
    checked = sum(v for k, v in c.items() if k != "not checked")
    tested = checked - c["no tests"]
    return {
        "mutants": sum(c.values()),
        "checked": checked,
        "killed": c["killed"],
        "survived": c["survived"],
        "no tests": c["no tests"],
        "timeout": c["timeout"],
        "other": checked - c["killed"] - c["survived"] - c["no tests"] - c["timeout"],
        "score": round(100.0 * (c["killed"] + c["timeout"]) / tested, 1) if tested else None,
    }


def print_table(table: dict) -> None:
    cols = ["mutants", "checked", "killed", "survived", "no tests", "timeout", "other", "score"]
    print(f"{'module':<30}" + "".join(f"{c:>10}" for c in cols))
    for m, row in table.items():
        print(f"{m:<30}" + "".join(f"{row[c] if row[c] is not None else '-':>10}" for c in cols))


def keep_functions(codes: dict, functions: list[str]) -> dict:
    if not functions:
        return codes
    keep = tuple(f"x_{f}__" for f in functions) + tuple(f"ǁ{f}__" for f in functions)
    return {n: c for n, c in codes.items() if any(k in n for k in keep)}


def run(module: str, names: list[str], max_children: int) -> None:
    """mutmut on one module in its scratch root (PYTHONPATH cleared: the mutants must win)."""
    root = prepare(module)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    cmd = ["mutmut", "run", "--max-children", str(max_children), *names]
    subprocess.run(cmd, cwd=root, env=env, check=False)


def recheck(module: str, names: list[str]) -> None:
    """Run each named mutant against the module's whole test selection (not only the tests
    mutmut's traced run tied to its function: a fixture built in one test's setup is tied to
    that test alone, so a mutant of a constructor escapes the tests that use its object), with
    the current tests; the exit codes go to ``recheck.json`` and :func:`results` counts a
    failure as killed."""
    root = prepare(module)
    mutants = root / "mutants"
    shutil.copytree(root / "tests", mutants / "tests", dirs_exist_ok=True)
    out = root / "recheck.json"
    done = json.loads(out.read_text()) if out.exists() else {}
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    for i, name in enumerate(names):
        cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-m", "not slow", "-p",
               "no:cacheprovider", *MODULES[module][1]]  # fmt: skip
        run_env = {**env, "MUTANT_UNDER_TEST": name}
        try:
            rc = subprocess.run(
                cmd, cwd=mutants, env=run_env, capture_output=True, timeout=RECHECK_TIMEOUT
            ).returncode
        except subprocess.TimeoutExpired:
            rc = 36
        done[name] = rc
        out.write_text(json.dumps(done, indent=1) + "\n")
        print(f"  {i + 1}/{len(names)} {name}: {STATUS.get(rc, rc)}", flush=True)


def show(module: str, name: str, sources: dict) -> str:
    """A mutant's diff against its function, read from the mutated file (what ``mutmut show``
    prints, without starting mutmut for each)."""
    path = SCRATCH / slug(module) / "mutants" / MODULES[module][0]
    if path not in sources:
        tree = ast.parse(path.read_text())
        sources[path] = {
            n.name: ast.unparse(n).splitlines()
            for n in ast.walk(tree)
            if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
        }
    funcs, short = sources[path], name.rsplit(".", 1)[1]
    base = short.rsplit("__mutmut_", 1)[0] + "__mutmut_orig"
    orig = funcs.get(base, [])
    mutant = [line.replace(short, base) for line in funcs.get(short, [])]  # only the change
    diff = difflib.unified_diff(orig, mutant, lineterm="", n=1)
    return "\n".join("    " + line for line in list(diff)[2:])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("modules", nargs="*", help=f"of {', '.join(MODULES)} (default: all)")
    ap.add_argument("--function", action="append", default=[], help="only this function")
    ap.add_argument("--max-children", type=int, default=1, help="parallel test runs")
    ap.add_argument("--rerun-survivors", action="store_true", help="check the survivors again")
    ap.add_argument("--recheck", action="store_true", help="survivors on the whole selection")
    ap.add_argument("--report", action="store_true", help="do not run: report the last run")
    ap.add_argument("--survivors", action="store_true", help="print each survivor's diff")
    args = ap.parse_args(argv)
    modules = args.modules or list(MODULES)
    unknown = [m for m in modules if m not in MODULES]
    if unknown:
        ap.error(f"unknown module(s) {unknown}; expected some of {list(MODULES)}")
    table, survivors = {}, {}
    for m in modules:
        if args.recheck:
            left = keep_functions(results(m), args.function)
            recheck(m, sorted(n for n, c in left.items() if c == 0))
        elif not args.report:
            if args.rerun_survivors:
                left = keep_functions(results(m), args.function)
                names = sorted(n for n, c in left.items() if c == 0)
            else:  # every mutant of the module (only_mutate): cached results are kept
                names = globs(m, args.function) if args.function else []
            if names or not args.rerun_survivors:
                run(m, names, args.max_children)
        codes = keep_functions(results(m), args.function)
        table[m] = score_row(codes)
        survivors[m] = sorted(n for n, c in codes.items() if c == 0)
    print_table(table)
    sources: dict = {}
    for m, names in survivors.items():
        print(f"\n{m}: {len(names)} survivors")
        for n in names:
            print(" ", n)
            if args.survivors:
                print(show(m, n, sources))
    if SCRATCH.exists():
        out = {"table": table, "survivors": survivors}
        (SCRATCH / "summary.json").write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
