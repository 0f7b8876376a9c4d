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
``--rerun-survivors`` checks the last run's survivors (and the mutants no test reached) again,
with today's tests and code (but the module's own, mutated, file), each against the module's
whole test selection (:func:`tie_every_test`).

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
import signal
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
    "dense": (
        "rabbit_pin/solver/dense.py",
        ["tests/test_limits.py", "tests/test_formulations_time_polynomial.py"],
    ),
    "solution": (
        "rabbit_pin/solution.py",
        ["tests/test_solution.py", "tests/test_body_clearance.py"],
    ),
    "body": ("rabbit_pin/body.py", ["tests/test_body_clearance.py", "tests/test_limits.py"]),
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


def unchecked(module: str, functions: list[str]) -> list[str]:
    """The functions' mutants not checked yet (all of them before the first run): mutmut
    checks every mutant it is named again, so a resumed run names only these."""
    codes = keep_functions(results(module), functions)
    return sorted(n for n, c in codes.items() if c is None) if codes else globs(module, functions)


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


def run(module: str, names: list[str], max_children: int, minutes: float | None) -> None:
    """mutmut on one module in its scratch root (PYTHONPATH cleared: the mutants must win),
    stopped after ``minutes`` if given (mutmut saves each result as it comes: a later run
    goes on with the mutants not checked yet; mutmut checks those with the fastest tests
    first)."""
    root = prepare(module)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    cmd = ["mutmut", "run", "--max-children", str(max_children), *names]
    metas = sorted((root / "mutants").rglob("*.py.meta"))
    saved = {m: m.read_text() for m in metas}
    proc = subprocess.Popen(cmd, cwd=root, env=env, start_new_session=True)
    try:
        proc.wait(timeout=None if minutes is None else 60.0 * minutes)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGTERM)  # mutmut and the test run it forked
        proc.wait()
        print(f"stopped after {minutes} min", flush=True)
        for meta, text in saved.items():
            repair(meta, text)


def repair(meta: Path, before: str) -> None:
    """A .meta file mutmut was writing when it was stopped: keep its complete leading entries
    (the exit codes come first) and take the rest from the copy made before the run."""
    text = meta.read_text()
    try:
        json.loads(text)
        return
    except json.JSONDecodeError:
        pass
    old = json.loads(before)
    for m in reversed(list(re.finditer(r'\n    "([a-z_]+)": ', text))):
        try:
            new = json.loads(text[: m.start()].rstrip().rstrip(",") + "\n}")
        except json.JSONDecodeError:
            continue
        meta.write_text(json.dumps({**old, **new}, indent=4))
        print(f"repaired {meta.name}: kept {list(new)}", flush=True)
        return
    meta.write_text(before)


def tie_every_test(module: str) -> None:
    """Tie every function of the module to every test of its selection in mutmut's stats, so
    that a rerun checks each named mutant against the whole selection (mutmut ties a
    module-scoped fixture's construction to the first test that builds it, and a mutant of
    a constructor escapes the tests that use the object). The fastest tests still run first
    and a run stops at the first failure, so only survivors pay for the whole selection."""
    root = prepare(module)
    mutants = root / "mutants"
    shutil.copytree(root / "tests", mutants / "tests", dirs_exist_ok=True)
    for src in (root / "rabbit_pin").rglob("*.py"):  # today's code, but the mutated module
        rel = src.relative_to(root)
        if rel.as_posix() != MODULES[module][0]:
            shutil.copy2(src, mutants / rel)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    cmd = [sys.executable, "-m", "pytest", "--collect-only", "-q", "-m", "not slow", "-p",
           "no:cacheprovider", *MODULES[module][1]]  # fmt: skip
    out = subprocess.run(cmd, cwd=mutants, env=env, capture_output=True, text=True).stdout
    ids = sorted(line.strip() for line in out.splitlines() if "::" in line)
    path = mutants / "mutmut-stats.json"
    stats = json.loads(path.read_text())
    functions = {n.rsplit("__mutmut_", 1)[0] for n in results(module)}
    for f in functions:
        stats["tests_by_mangled_function_name"][f] = ids
    for i in ids:
        stats["duration_by_test"].setdefault(i, 1.0)
    path.write_text(json.dumps(stats))
    print(f"{module}: {len(functions)} functions tied to {len(ids)} tests", flush=True)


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
    ap.add_argument("--minutes", type=float, help="stop each module's run after this long")
    ap.add_argument("--rerun-survivors", action="store_true", help="check the survivors again")
    ap.add_argument("--report", action="store_true", help="do not run: report the last run")
    ap.add_argument("--survivors", action="store_true", help="print each survivor's diff")
    args = ap.parse_args(argv)
    modules = args.modules or list(MODULES)
    unknown = [m for m in modules if m not in MODULES]
    if unknown:
        ap.error(f"unknown module(s) {unknown}; expected some of {list(MODULES)}")
    table, survivors = {}, {}
    for m in modules:
        if not args.report:
            if args.rerun_survivors:
                tie_every_test(m)
                left = keep_functions(results(m), args.function)
                names = sorted(n for n, c in left.items() if c in (0, 5, 33))  # and untested
            else:  # every mutant of the module (only_mutate): cached results are kept
                names = unchecked(m, args.function) if args.function else []
            if names or not args.rerun_survivors:
                run(m, names, args.max_children, args.minutes)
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
