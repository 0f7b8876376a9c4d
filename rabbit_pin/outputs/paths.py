"""Output paths checked before any work, and one file written atomically (see
:mod:`rabbit_pin.outputs`)."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from ..errors import OutputError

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
    if p.is_symlink() and not p.exists():
        raise OutputError(f"{p}: is a broken symbolic link; expected a directory for {what}")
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


def replace_with(path: str | os.PathLike, write: Callable[[Path], object]) -> Path:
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
