"""The package's shape: no import cycle, no private name used across modules, no oversized
module or function, every imported distribution declared.

Imports are read from the source with :mod:`ast`, including the ones inside functions (a lazy
import is still a dependency), so a cycle cannot hide behind a deferred import. Imports under
``if TYPE_CHECKING:`` are left out: they are never executed (annotations only).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "rabbit_pin"
#: Limits a reader can take in (the review asked for ~400 and ~80).
MAX_MODULE_LINES = 450
MAX_FUNCTION_LINES = 80


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _resolve(module: str, node: ast.ImportFrom, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str, path: Path, modules: dict) -> list[tuple[str, str]]:
    """(imported module, imported name or '') pairs of a module, inside functions too."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):  # drop the annotation-only imports
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING":
            node.body = []
    out = []
    is_package = path.name == "__init__.py"
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, "") for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node, is_package)
            for a in node.names:
                sub = f"{target}.{a.name}"
                out.append((sub, "") if sub in modules else (target, a.name))
    return out


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    graph = {m: set() for m in modules}
    for m, path in modules.items():
        for target, _ in _imports(m, path, modules):
            # importing a.b.c runs a/__init__ and a.b/__init__ too: depend on the module itself
            if target in modules and target != m:
                graph[m].add(target)
    return graph


def _package_init(m: str, target: str) -> bool:
    """A package's __init__ re-exporting its own submodules is not a cycle of concepts."""
    return target.startswith(m + ".") or m.startswith(target + ".")


def test_no_import_cycle():
    graph = _graph()
    edges = {m: {t for t in ts if not _package_init(m, t)} for m, ts in graph.items()}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for t in sorted(edges[m]):
            if state.get(t) == 1:
                cycle = stack[stack.index(t) :] + [t]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if t not in state:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m)


def test_no_private_name_crosses_modules():
    modules = _modules()
    bad = []
    for m, path in modules.items():
        for target, name in _imports(m, path, modules):
            if target.startswith("rabbit_pin") and name.startswith("_") and name != "__version__":
                bad.append(f"{m} imports {target}.{name}")
    assert not bad, bad


def test_modules_and_functions_stay_readable():
    long_modules, long_functions = [], []
    for m, path in _modules().items():
        text = path.read_text()
        if text.count("\n") > MAX_MODULE_LINES:
            long_modules.append(f"{m}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long_functions.append(f"{m}.{node.name}: {n} lines")
    assert not long_modules, long_modules
    assert not long_functions, long_functions


#: import name -> distribution, where they differ
DISTRIBUTIONS = {
    "pinocchio": "pin",
    "yaml": "pyyaml",
    "zmq": "pyzmq",
    "distributed": "dask",
    "tomllib": None,
    "tomli": "tomli",
}


def test_every_imported_distribution_is_declared():
    tomllib = pytest.importorskip("tomllib" if sys.version_info >= (3, 11) else "tomli")
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = {
        d.split(";")[0].split("[")[0].split(">")[0].split("=")[0].split("<")[0].strip()
        for d in meta["dependencies"]
    }
    for extra in meta.get("optional-dependencies", {}).values():
        declared |= {d.split("[")[0].split(">")[0].split("=")[0].strip() for d in extra}
    modules = _modules()
    missing = set()
    for m, path in modules.items():
        for target, _ in _imports(m, path, modules):
            top = target.split(".")[0]
            if not top or top == "rabbit_pin" or top in sys.stdlib_module_names:
                continue
            dist = DISTRIBUTIONS.get(top, top)
            if dist is not None and dist.replace("_", "-") not in declared:
                missing.add(f"{top} (in {m})")
    assert not missing, sorted(missing)
