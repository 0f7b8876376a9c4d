"""The documentation holds together: README.md and docs/*.md.

* every relative link (and image) resolves to a file of the repository, and an anchor
  (``page.md#heading``) to a heading of that page; every docs page is reachable from the README;
* the README's two setup commands are the ones of issue 16, and its test command is the one
  ``.ci/run`` runs; the README stays short (the hook warns above 170 lines);
* every ``rabbit-pin ...`` command in a fenced shell block parses with the CLI's own parser,
  every script a shell block runs exists and imports, and every file or folder those commands
  write is ignored by git (or tracked);
* every fenced Python block runs (slow; but for the few in ``NOT_RUN``, said why);
* every generated table (``<!-- table: NAME ... -->``, and the README's results table) is what
  its generator in ``tests/doc_tables.py`` makes of the committed outputs; every other table of
  figures says when, at which commit and by which command it was measured.

``python tests/test_docs.py`` rewrites the generated tables from their sources (after
``python tools/golden.py --update``, or a new benchmarks/*.json); ``python tests/test_docs.py
--record NAME`` runs the docs' commands of ``doc_tables.RECORDS[NAME]`` once and writes
``docs/results/NAME.json`` (then rewrite the tables).
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import doc_tables  # noqa: E402  (tests/ is not a package)

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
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


# --- generated tables and dated ones ----------------------------------------------------------

#: "measured on DATE at commit SHA by COMMAND", in a table's section above it.
MEASURED = re.compile(r"[Mm]easured on (\d{4}-\d{2}-\d{2}) at commit ([0-9a-f]{7,40}) by \S")
#: A number with a decimal point (a figure, not a count or a symbol).
FIGURE = re.compile(r"(?<![\w.])\d+\.\d+")
PAGES_WITH_TABLES = [p for p in PAGES if doc_tables.blocks(p.read_text())]


def _rel(page: Path) -> str:
    return page.relative_to(ROOT).as_posix()


@pytest.mark.parametrize("page", PAGES_WITH_TABLES, ids=_rel)
def test_generated_tables_are_what_their_sources_give(page):
    """Each marked table, and its marker line, is what its generator makes now."""
    bad = []
    for m in doc_tables.blocks(page.read_text()):
        name = doc_tables.block_name(m)
        assert name in doc_tables.TABLES, f"{_rel(page)}: no generator for table {name!r}"
        want = doc_tables.TABLES[name][0]().splitlines()
        got = m.group("body").strip("\n").splitlines()
        if not m.group("legacy") and m.group("open") != doc_tables.marker(name):
            bad.append(f"table {name}: marker line {m.group('open')!r}")
        pairs = zip(got, want, strict=False)  # a length difference is reported below
        diff = [f"{g!r} but its sources give {w!r}" for g, w in pairs if g != w]
        if len(got) != len(want):
            diff.append(f"{len(got)} lines but its sources give {len(want)}")
        if diff:
            bad.append(f"table {name}: {diff[0]}")
    assert not bad, f"{_rel(page)}: " + "; ".join(bad) + f"; rewrite with {doc_tables.REFRESH}"


def test_every_generator_has_its_table():
    used = [doc_tables.block_name(m) for p in PAGES for m in doc_tables.blocks(p.read_text())]
    assert sorted(set(used)) == sorted(doc_tables.TABLES), "generators without a table"
    assert len(used) == len(set(used)), "a generated table appears twice"


def _tables(text: str):
    """(first line number, the lines) of every Markdown table outside fenced blocks."""
    lines = text.splitlines()
    fenced = False
    i = 0
    while i < len(lines):
        if lines[i].startswith("```"):
            fenced = not fenced
        is_head = lines[i].lstrip().startswith("|") and i + 1 < len(lines)
        if not fenced and is_head and re.match(r"\s*\|[-| :]+\|\s*$", lines[i + 1]):
            j = i
            while j < len(lines) and lines[j].lstrip().startswith("|"):
                j += 1
            yield i, lines[i:j]
            i = j
        else:
            i += 1


def _fenced(lines: list[str]) -> list[bool]:
    """Per line: inside a fenced block (the fences included)."""
    out, inside = [], False
    for line in lines:
        fence = line.startswith("```")
        out.append(inside or fence)
        inside = inside != fence
    return out


def _known_commit(sha: str) -> bool:
    proc = subprocess.run(
        ["git", "cat-file", "-e", f"{sha}^{{commit}}"], cwd=ROOT, capture_output=True
    )
    return proc.returncode == 0


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_tables_of_figures_are_generated_or_dated(page):
    """A table with figures in it is generated, or its section (from the heading above it to
    the table) says "measured on DATE at commit SHA by COMMAND", a commit of this repository."""
    text = page.read_text()
    spans = [(text[: m.start()].count("\n"), text[: m.end()].count("\n")) for m in
             doc_tables.blocks(text)]  # fmt: skip
    lines = text.splitlines()
    fenced = _fenced(lines)
    bad = []
    for start, rows in _tables(text):
        if any(a <= start <= b for a, b in spans):
            continue
        body = " ".join(CODE_SPAN.sub("", r) for r in rows[2:])
        if not FIGURE.search(body):
            continue
        heads = (i for i in range(start) if re.match(r"#{1,6} ", lines[i]) and not fenced[i])
        heading = max(heads, default=0)
        above = " ".join(lines[heading:start])
        m = MEASURED.search(above)
        if m is None:
            bad.append(f"line {start + 1} ({rows[0][:40]}...): neither generated nor dated")
        elif shutil.which("git") and (ROOT / ".git").exists() and not _known_commit(m.group(2)):
            bad.append(f"line {start + 1}: commit {m.group(2)} is not in this repository")
    assert not bad, f"{_rel(page)}: " + "; ".join(bad)


def test_readme_is_short():
    n = len(README.read_text().splitlines())
    assert n <= 170, f"README.md has {n} lines; move detail to docs/ (the aim is ~150)"


# --- what the documented commands run and write -------------------------------------------------

SCRIPT = re.compile(r"(?:^|\s)python\s+((?:benchmarks|tools|examples|tests)/[\w/]+\.py)")


def _shell_lines():
    for page in PAGES:
        for block in re.findall(
            r"^```(?:bash|sh|console)\n(.*?)^```", page.read_text(), re.M | re.S
        ):
            for line in block.replace("\\\n", " ").splitlines():
                yield page, re.sub(r"\[[^\]]*\]", "", _uncomment(line))


def _scripts() -> list[str]:
    """The scripts shell blocks and code spans run (``python benchmarks/run.py ...``)."""
    spans = [span for page in PAGES for span in CODE_SPAN.findall(FENCE.sub("", page.read_text()))]
    lines = [line for _, line in _shell_lines()] + [span.strip("`") for span in spans]
    return sorted({s for line in lines for s in SCRIPT.findall(line)})


def test_documented_scripts_exist_and_import():
    """Every script a docs shell block runs is in the repository and its imports resolve
    (each run as a module, not as __main__: nothing is solved), all in one process."""
    scripts = _scripts()
    assert len(scripts) >= 10, scripts
    missing = [s for s in scripts if not (ROOT / s).exists()]
    assert not missing, f"no such file: {missing}"
    code = (
        "import runpy, sys, traceback\n"
        "for path in sys.argv[1:]:\n"
        "    sys.path.insert(0, path.rsplit('/', 1)[0])\n"
        "    try:\n"
        "        runpy.run_path(path, run_name='docs_check')\n"
        "    except BaseException as exc:\n"
        "        print(f'{path}: {type(exc).__name__}: {exc}')\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, *(str(ROOT / s) for s in scripts)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert proc.returncode == 0, proc.stderr.strip().splitlines()[-1:]
    failed = [ln for ln in proc.stdout.splitlines() if ln.startswith(str(ROOT))]
    assert not failed, failed


#: Options of documented commands that name a file or folder they write.
WRITES = ("--output", "-o", "--html", "--json")


def _written() -> list[tuple[str, str]]:
    out = set()
    for page, line in _shell_lines():
        for part in re.split(r"&&|;|\|", line):
            words = shlex.split(part.strip().lstrip("$ "))
            for i, w in enumerate(words[:-1]):
                if w in WRITES and words[i + 1] != "...":
                    out.add((_rel(page), words[i + 1]))
            if words[:2] == ["python", "tests/five_link_urdf.py"] and len(words) > 2:
                out.add((_rel(page), words[2]))
    return sorted(out)


def test_what_the_documented_commands_write_is_ignored_or_tracked():
    if not shutil.which("git") or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    bad = []
    for where, target in _written():
        ignored = subprocess.run(  # as a file, or as a folder (a pattern "/out/")
            ["git", "check-ignore", "--no-index", target, f"{target}/"],
            cwd=ROOT,
            capture_output=True,
        )
        tracked = subprocess.run(
            ["git", "ls-files", "--error-unmatch", target], cwd=ROOT, capture_output=True
        )
        if ignored.returncode != 0 and tracked.returncode != 0:
            bad.append(f"{where}: {target}")
    assert not bad, "written by documented commands, unknown to .gitignore: " + ", ".join(bad)


def test_no_file_points_outside_the_repository():
    """The model, the docs and the code name only files a clone has (no ../shared/...)."""
    bad = []
    for path in [*ROOT.glob("models/*"), *PAGES, *ROOT.glob("rabbit_pin/**/*.py")]:
        if re.search(r"\.\./shared/|/work/", path.read_text(errors="replace")):
            bad.append(_rel(path))
    assert not bad, bad
    urdf = (ROOT / "models" / "rabbit.urdf").read_text()
    for ref in re.findall(r"[\w./-]+\.md\b", urdf):
        assert (ROOT / ref).exists(), f"models/rabbit.urdf names {ref}, not in the repository"


def main(argv: list[str]) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="rewrite the docs' generated tables")
    ap.add_argument("pages", nargs="*", type=Path, help="only these pages (default: all)")
    ap.add_argument("--check", action="store_true", help="only say which tables differ")
    ap.add_argument("--record", metavar="NAME", choices=sorted(doc_tables.RECORDS))
    ap.add_argument("--in", dest="where", type=Path, help="scratch folder of --record")
    ap.add_argument("--collect", action="store_true", help="--record from outputs already there")
    ap.add_argument("--commit", help="the commit the recorded outputs were made at")
    args = ap.parse_args(argv)
    if args.record:
        where = args.where or doc_tables.scratch()
        path = doc_tables.record(args.record, where, not args.collect, args.commit)
        print(f"wrote {path}")
        return 0
    stale = 0
    for page in [p.resolve() for p in args.pages] or PAGES:
        text = page.read_text()
        fresh = doc_tables.render(text)
        if fresh != text:
            stale += 1
            print(f"{_rel(page)}: {'differs' if args.check else 'rewritten'}")
            if not args.check:
                page.write_text(fresh)
    return 1 if stale and args.check else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
