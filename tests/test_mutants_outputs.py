"""The output layer's small contracts that the end-to-end output tests pass by: the atomic
replacement of a file (its mode, no temporary left behind), ... (issue #30's hand-planted
mutation pass; the comments name the mutant each test was written against)."""

from __future__ import annotations

import os
import stat

import pytest

from rabbit_pin.outputs.paths import replace_with


def test_replace_with_leaves_an_ordinary_readable_file(tmp_path):
    """A file written through replace_with has the mode of an ordinary file (0644: readable by
    others, e.g. a web server serving a report), not mkstemp's private 0600, whether it is new
    or replaces one."""
    target = tmp_path / "report.html"
    replace_with(target, lambda tmp: tmp.write_text("<html></html>"))
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o644
    replace_with(target, lambda tmp: tmp.write_text("<html>2</html>"))
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o644
    assert target.read_text() == "<html>2</html>"
    # U11 (chmod dropped)


def test_replace_with_that_fails_leaves_the_old_file_and_no_temporary(tmp_path):
    """A write that raises leaves the file as it was and no temporary file in the folder."""
    target = tmp_path / "solution.json"
    target.write_text("old")

    def broken(tmp):
        tmp.write_text("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        replace_with(target, broken)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["solution.json"]
    # U12 (the temporary file left on failure)
