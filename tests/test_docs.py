"""The documentation holds together: README.md and docs/*.md.

* every relative link (and image) resolves to a file of the repository, and an anchor
  (``page.md#heading``) to a heading of that page;
* the README's two setup commands are the ones of issue 16, and its test command is the one
  ``.ci/run`` runs;
* every ``rabbit-pin ...`` command in a fenced shell block parses with the CLI's own parser;
* every fenced Python block runs (slow; but for the few in ``NOT_RUN``, said why);
* the README's results table agrees with the golden outputs (``tests/golden/*.json``).

The results table is generated from the golden files: after ``python tools/golden.py --update``,
print a fresh one with ``python tests/test_docs.py`` and paste it between the README's
``results-table`` markers (the wall times live in docs/benchmarks.md).
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
GOLDEN = ROOT / "tests" / "golden"
#: Pages other developers are writing: a link to one is checked once it exists.
PENDING = {"docs/periodic-tau-v.md"}
SETUP = 'pip install -e ".[test]" && rabbit-pin climb --output out'

LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.M | re.S)
CODE_SPAN = re.compile(r"`[^`\n]*`")


def _prose(text: str) -> str:
    """The text without fenced blocks and code spans (links there are not links)."""
    return CODE_SPAN.sub("", FENCE.sub("", text))


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces -> '-'."""
    text = re.sub(r"[`*]|\[|\]\([^)]*\)", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    out, seen = set(), {}
    for line in FENCE.sub("", page.read_text()).splitlines():
        m = re.match(r"#{1,6}\s+(.*)", line)
        if m:
            slug = _slug(m.group(1))
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def _links(page: Path) -> list[str]:
    return LINK.findall(_prose(page.read_text()))


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    bad = []
    for target in _links(page):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        rel = file.relative_to(ROOT).as_posix() if file.is_relative_to(ROOT) else str(file)
        if not file.is_relative_to(ROOT):
            bad.append(f"{target}: outside the repository (a clone has only the repository)")
        elif not file.exists():
            if rel not in PENDING:
                bad.append(f"{target}: no such file {rel}")
        elif anchor and file.suffix == ".md" and anchor not in _anchors(file):
            bad.append(f"{target}: no heading #{anchor} in {rel}")
    assert not bad, f"{page.name}: " + "; ".join(bad)


def test_every_docs_page_is_reachable_from_the_readme():
    """Following links from README.md reaches every page of docs/."""
    seen, todo = {README.resolve()}, [README]
    while todo:
        page = todo.pop()
        for target in _links(page):
            path = target.partition("#")[0]
            if re.match(r"[a-z][a-z0-9+.-]*:", target) or not path.endswith(".md"):
                continue
            file = (page.parent / path).resolve()
            if file.exists() and file not in seen:
                seen.add(file)
                todo.append(file)
    missing = {p.resolve() for p in PAGES} - seen
    assert not missing, sorted(p.name for p in missing)


def test_readme_commands_are_the_setup_and_ci_commands():
    text = README.read_text()
    ci = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()]
    test_cmd = [ln for ln in ci if ln.startswith("python -m pytest")]
    assert test_cmd == ["python -m pytest -q -n 2 --dist loadgroup"]
    blocks = "\n".join(FENCE.findall(text))
    commands = [_uncomment(ln).strip() for ln in blocks.splitlines()]
    assert SETUP in commands
    assert test_cmd[0] in commands


def _uncomment(line: str) -> str:
    return re.sub(r"(^|\s)#.*$", "", line)


def _cli_commands():
    for page in PAGES:
        text = page.read_text()
        for block in re.findall(r"^```(?:bash|sh|console)\n(.*?)^```", text, re.M | re.S):
            joined = block.replace("\\\n", " ")
            for line in joined.splitlines():
                line = re.sub(r"\[[^\]]*\]", "", _uncomment(line))  # [optional] parts
                for part in re.split(r"&&|;", line):
                    words = shlex.split(part.strip().lstrip("$ "))
                    if words[:1] == ["rabbit-pin"]:
                        yield page.relative_to(ROOT).as_posix(), words[1:]


@pytest.mark.parametrize("where,args", list(_cli_commands()), ids=lambda x: str(x)[:60])
def test_documented_cli_commands_parse(where, args):
    from rabbit_pin.cli import get_argument_parser

    try:
        get_argument_parser().parse_args(args)
    except SystemExit as exc:
        pytest.fail(f"{where}: rabbit-pin {' '.join(args)} does not parse (exit {exc.code})")


#: Python blocks not run: (substring, why)
NOT_RUN = (
    ("my_biped.urdf", "a placeholder for the reader's own URDF"),
    ('bolt = rp.load_biped("bolt")', "Bolt's climb takes ~15 s; tests/test_robots.py solves it"),
)


def _python_blocks():
    for page in PAGES:
        for i, block in enumerate(
            re.findall(r"^```python\n(.*?)^```", page.read_text(), re.M | re.S)
        ):
            yield pytest.param(block, id=f"{page.relative_to(ROOT).as_posix()}[{i}]")


@pytest.mark.slow
@pytest.mark.parametrize("code", list(_python_blocks()))
def test_python_blocks_run(code, tmp_path):
    for text, why in NOT_RUN:
        if text in code:
            pytest.skip(why)
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]


# --- the results table ------------------------------------------------------------------------

CASES = ("climb", "descend", "walk")
PAPER = {  # what the paper says about its climb, per row
    "cost": "not given",
    "max_abs_u": '"good margin" from 150',
    "max_abs_dq": '"far from" 10',
    "max_friction": "0.69",
    "min_fz": "—",
    "max_abs_tau_v": '"very well satisfied"',
    "min_clearance": "touches nothing",
    "boundary_error": "—",
    "periodicity_residual": "not discussed",
    "iterations": "—",
}
#: key -> (row label, format, relative tolerance of the check against the golden value)
ROWS = {
    "cost": ("cost J = ∫Σu² dt [N²·m²·s]", "{:.2f}", 2e-3),
    "max_abs_u": (
        "max \\|u\\| (stance knee, stance hip, swing hip, swing knee) [N·m]",
        "{:.1f}",
        0.05,
    ),
    "max_abs_dq": ("max \\|dq\\| [rad/s]", "{:.2f}", 0.05),
    "max_friction": ("max required friction \\|F_x\\|/F_z", "{:.3f}", 0.05),
    "min_fz": ("min F_z [N]", "{:.1f}", 0.05),
    "max_abs_tau_v": ("max \\|tau_v\\| on the dense grid [N·m]", "{:.3f}", 0.05),
    "min_clearance": ("min swing-tibia clearance [m]", "{:.4f}", 0.05),
    "boundary_error": ("boundary error [rad]", "{:.0f}", 0.0),
    "periodicity_residual": (
        "periodicity \\|dq(0) − dq⁺\\| [rad/s] (not required here)",
        "{:.2f}",
        0.1,
    ),
    "iterations": ("iterations / dense-grid rounds", "{:d}", None),  # not checked
}
HEADER = "| metric | climb (+20 cm) | descent (−20 cm) | level | paper (climb) |"


def _values(case: str, key: str) -> list:
    d = json.loads((GOLDEN / f"{case}.json").read_text())
    if key == "cost":
        return [d["cost"]]
    if key == "iterations":
        return [d["iterations"], len(d["solver"]["rounds"])]
    v = d["metrics"][key]
    return list(v) if isinstance(v, list) else [v]


def results_table() -> str:
    """The README's results table, from tests/golden/{climb,descend,walk}.json."""
    lines = [HEADER, "|---|---|---|---|---|"]
    for key, (label, fmt, _) in ROWS.items():
        cells = []
        for case in CASES:
            vals = _values(case, key)
            if key == "iterations":
                cells.append(f"{vals[0]} / {vals[1]}")
            else:
                cells.append(", ".join(fmt.format(v) for v in vals))
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {PAPER[key]} |")
    return "\n".join(lines)


def _readme_table() -> list[str]:
    text = README.read_text()
    m = re.search(r"<!-- results-table.*?-->\n(.*?)\n<!-- /results-table -->", text, re.S)
    assert m, "README.md: no <!-- results-table --> ... <!-- /results-table --> block"
    return m.group(1).strip().splitlines()


def test_readme_results_table_matches_the_golden_outputs():
    rows = _readme_table()
    assert rows[0] == HEADER
    body = {}
    for row in rows[2:]:
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", row.strip())[1:-1]]
        body[cells[0]] = cells[1:]
    for key, (label, _, rtol) in ROWS.items():
        assert label in body, f"README results table: no row {label!r}"
        assert body[label][3] == PAPER[key]
        if rtol is None:
            continue
        for case, cell in zip(CASES, body[label][:3], strict=True):
            got = [float(x) for x in re.findall(r"-?\d+(?:\.\d+)?(?:e-?\d+)?", cell)]
            want = _values(case, key)
            assert got == pytest.approx(want, rel=rtol, abs=1e-3), (
                f"README results table, {label}, {case}: {cell} but tests/golden/{case}.json "
                f"says {want}; print a fresh table with `python tests/test_docs.py`"
            )


if __name__ == "__main__":
    sys.stdout.write(results_table() + "\n")
