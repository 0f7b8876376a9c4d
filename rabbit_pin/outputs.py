"""Where results go: output paths checked before any work, one run per directory, written
atomically.

Every entry point that writes checks its output paths first (:func:`check_output_dir`,
:func:`check_output_file`), so a bad ``-o`` fails in one line before a solve, a simulation or a
sweep, not as a traceback after it.

A step's output directory holds the files of one run (:data:`RUN_FILES`). A run writes them
into a hidden staging folder inside it (:class:`RunDirectory`); only when they are all written
are they moved in (``os.replace``, each atomic), after the files of the previous run that the
new one does not write are removed (a ``simulation.json`` of the old solution included). An
interrupted run leaves the directory as it was. A run that did not succeed never replaces an
earlier success: it is written beside it as ``solution.failed.json`` (alone, no figures), and
the successful run stays intact; a later success removes it.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from .errors import OutputError

#: The files a step run (climb, descend, walk) and its follow-ups write into its directory.
RUN_FILES = (
    "solution.json",
    "solution.failed.json",
    "torques.png",
    "friction.png",
    "angles.png",
    "stick.png",
    "report.html",
    "simulation.json",
)
#: Written beside an earlier success by a run that did not succeed.
FAILED_NAME = "solution.failed.json"
#: Suffixes that say a path names a file, refused where a directory is expected.
FILE_SUFFIXES = (".json", ".png", ".html", ".csv", ".txt", ".toml", ".urdf")


def _probe(folder: Path, what: str) -> None:
    """A file can be created (and removed) in ``folder``."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".write-test-")
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        raise OutputError(f"{folder}: cannot write {what} there ({exc.strerror or exc})") from None


def check_output_dir(
    path: str | os.PathLike, what: str = "the results", create: bool = True
) -> Path:
    """The output directory ``path``, created if missing (``create``; otherwise its nearest
    existing folder must be a writable directory) and checked writable.

    Raises
    ------
    OutputError
        ``path`` is an existing file, names a file (a suffix of :data:`FILE_SUFFIXES`), or
        cannot be created or written.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputError(f"{p}: exists and is not a directory; expected a directory for {what}")
    if not p.exists() and p.suffix.lower() in FILE_SUFFIXES:
        raise OutputError(
            f"{p}: names a file ({p.suffix}); expected a directory for {what}, e.g. "
            f"{p.with_suffix('')}"
        )
    if not create and not p.exists():
        base = next(a for a in p.absolute().parents if a.exists())
        if not base.is_dir():
            raise OutputError(f"{base}: is not a directory; cannot create {p} for {what}")
        if not os.access(base, os.W_OK | os.X_OK):
            raise OutputError(f"{p}: cannot create the directory ({base} is not writable)")
        return p
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{p}: cannot create the directory ({exc.strerror or exc})") from None
    _probe(p, what)
    return p


def check_output_file(
    path: str | os.PathLike, what: str, suffixes: tuple[str, ...] | None = None
) -> Path:
    """An output file ``path``: not a directory, the expected suffix, its folder writable
    (created if missing).

    Raises
    ------
    OutputError
    """
    p = Path(path)
    if p.is_dir():
        raise OutputError(f"{p}: is a directory; expected a file name for {what}")
    if suffixes and p.suffix.lower() not in suffixes:
        raise OutputError(f"{p}: expected a file name ending in {' or '.join(suffixes)} for {what}")
    parent = p.parent
    blocker = next((a for a in (parent, *parent.parents) if a.exists()), None)
    if blocker is not None and not blocker.is_dir():
        raise OutputError(f"{blocker}: is not a directory; cannot write {what} {p.name} there")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(
            f"{parent}: cannot create the directory for {what} {p.name} ({exc.strerror or exc})"
        ) from None
    _probe(parent, what)
    return p


def _succeeded(path: Path) -> bool:
    try:
        d = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(d, dict) and d.get("success") is True


class RunDirectory:
    """The output directory of one step run (see the module docstring).

    Use as a context manager: files go to :meth:`file` (the staging folder), :meth:`commit`
    moves them in; leaving the block without a commit (an error, Ctrl-C) removes them.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = check_output_dir(path, "the run's files")
        self.stage: Path | None = None

    def __enter__(self) -> RunDirectory:
        self.stage = Path(tempfile.mkdtemp(dir=self.path, prefix=".run-"))
        return self

    def __exit__(self, *exc) -> None:
        self.discard()

    def file(self, name: str) -> Path:
        """Where to write ``name`` of this run (inside the staging folder)."""
        if self.stage is None:
            raise OutputError(f"{self.path}: the run is not open (use it as a context manager)")
        return self.stage / name

    @property
    def has_success(self) -> bool:
        """The directory holds a successful earlier run."""
        return _succeeded(self.path / "solution.json")

    def commit(self, success: bool) -> list[Path]:
        """Move this run's files in; returns their final paths. A run that did not succeed,
        into a directory holding a success, keeps only its solution, as
        ``solution.failed.json``."""
        if self.stage is None:
            return []
        staged = sorted(p for p in self.stage.iterdir() if p.is_file())
        if not success and self.has_success:
            src = self.stage / "solution.json"
            out = []
            if src.exists():
                os.replace(src, self.path / FAILED_NAME)
                out.append(self.path / FAILED_NAME)
            self.discard()
            return out
        names = {p.name for p in staged}
        for stale in RUN_FILES:
            if stale not in names:
                with contextlib.suppress(FileNotFoundError):
                    (self.path / stale).unlink()
        # solution.json last: a reader that sees it sees the run's other files too
        staged.sort(key=lambda p: p.name == "solution.json")
        out = []
        for p in staged:
            os.replace(p, self.path / p.name)
            out.append(self.path / p.name)
        self.discard()
        return out

    def discard(self) -> None:
        if self.stage is not None:
            shutil.rmtree(self.stage, ignore_errors=True)
            self.stage = None


def replace_with(path: str | os.PathLike, write) -> Path:
    """Write a file through ``write(tmp_path)`` and a rename onto ``path`` (same folder), so
    that ``path`` is never half-written; returns ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix)
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
