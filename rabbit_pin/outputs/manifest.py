"""What the package wrote in a folder (its manifest), what counts as the package's, the kinds
of folders, and one file of a run folder written by a follow-up (see
:mod:`rabbit_pin.outputs`)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

from ..errors import OutputError
from .lock import STAGE_PREFIX, locked_directory
from .paths import replace_with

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
#: The manifest of a run folder: what the package wrote there.
MANIFEST_NAME = ".rabbit_pin-run.json"
MANIFEST_FORMAT = "rabbit_pin.run/1"
#: Files that make a folder a sweep's.
SWEEP_FILES = ("rows.jsonl", "sweep.json", "atlas.csv", "refined.jsonl")
#: The format markers of the package's JSON files (legacy ownership).
JSON_FORMATS = {
    "solution.json": "rabbit_pin.solution/",
    "solution.failed.json": "rabbit_pin.solution/",
    "simulation.json": "rabbit_pin.simulation/",
}


def file_digest(path: Path) -> dict:
    """``{"size": bytes, "sha256": hex}`` of a regular file."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
            size += len(block)
    return {"size": size, "sha256": h.hexdigest()}


def _version() -> str:
    """The package's version (read from the imported package: no import back up)."""
    return str(getattr(sys.modules.get("rabbit_pin"), "__version__", "unknown"))


def _plain_name(name: object) -> bool:
    return (
        isinstance(name, str)
        and name not in ("", ".", "..")
        and "/" not in name
        and "\\" not in name
        and "\0" not in name
    )


def _entries(value: object, where: str) -> dict[str, dict]:
    if not isinstance(value, dict):
        raise ValueError(f"'{where}' is not an object")
    for name, e in value.items():
        if not _plain_name(name):
            raise ValueError(f"'{where}' lists {name!r}, not a file name in the folder")
        if not (
            isinstance(e, dict)
            and isinstance(e.get("size"), int)
            and isinstance(e.get("sha256"), str)
            and re.fullmatch(r"[0-9a-f]{64}", e["sha256"])
        ):
            raise ValueError(f"'{where}.{name}' is not {{size, sha256}}")
    return value


def read_manifest(folder: Path) -> dict | None:
    """The manifest of ``folder`` (None if it has none): ``{"files": {name: entry},
    "pending": {...}}``.

    Raises
    ------
    OutputError
        The manifest exists but is not one the package wrote (hand-edited, a folder, a link).
    """
    path = Path(folder) / MANIFEST_NAME
    if not os.path.lexists(path):
        return None
    try:
        if path.is_symlink() or not path.is_file():
            raise ValueError("not a regular file")
        d = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(d, dict) or d.get("format") != MANIFEST_FORMAT:
            raise ValueError(f"no format {MANIFEST_FORMAT!r}")
        files = _entries(d.get("files"), "files")
        pending = _entries(d.get("pending", {}), "pending")
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise OutputError(
            f"{path}: not a rabbit_pin run manifest ({exc}); expected the file a run wrote "
            "(remove it, and the folder's files count as the user's)"
        ) from None
    return {**d, "files": files, "pending": pending}


def write_manifest(folder: Path, files: dict, pending: dict | None = None) -> None:
    d = {"format": MANIFEST_FORMAT, "kind": "step", "version": _version(), "files": files}
    if pending:
        d["pending"] = pending
    text = json.dumps(d, indent=1, sort_keys=True) + "\n"
    replace_with(folder / MANIFEST_NAME, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _head(path: Path, n: int = 65536) -> bytes:
    with open(path, "rb") as fh:
        return fh.read(n)


def _json_format(path: Path) -> str:
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return ""
    return d.get("format", "") if isinstance(d, dict) and isinstance(d.get("format"), str) else ""


def _looks_written_by_package(path: Path) -> bool:
    """A file of a folder without a manifest that looks like what the package writes."""
    name = path.name
    try:
        if name in JSON_FORMATS:
            return _json_format(path).startswith(JSON_FORMATS[name])
        if name.endswith(".png"):
            head = _head(path, 4096)
            return head.startswith(b"\x89PNG\r\n\x1a\n") and b"Matplotlib" in head
        if name.endswith(".html"):
            return b"<title>rabbit_pin" in _head(path)
    except OSError:
        return False
    return False


def legacy_run(folder: Path) -> bool:
    """A folder of an older version: a solution of the package, no manifest."""
    return any(
        regular_file(folder / n) and _json_format(folder / n).startswith(JSON_FORMATS[n])
        for n in ("solution.json", FAILED_NAME)
    )


def regular_file(path: Path) -> bool:
    return path.is_file() and not path.is_symlink()


def is_ours(path: Path, manifest: dict | None, legacy: bool | None = None) -> bool:
    """Whether the existing ``path`` is a file the package wrote and nobody changed since:
    listed in its folder's ``manifest`` with its current size and hash (or, without a
    manifest, in a ``legacy`` run folder and looking like the package's)."""
    path = Path(path)
    if not regular_file(path):
        return False
    if manifest is None:
        if legacy is None:
            legacy = legacy_run(path.parent)
        return legacy and _looks_written_by_package(path)
    known = [m.get(path.name) for m in (manifest["files"], manifest["pending"])]
    known = [e for e in known if e is not None]
    if not any(e["size"] == path.stat().st_size for e in known):
        return False
    digest = file_digest(path)["sha256"]
    return any(e["sha256"] == digest for e in known)


def foreign_message(folder: Path, names: list[str], doing: str) -> str:
    first = folder / names[0]
    kind = (
        "a symbolic link"
        if first.is_symlink()
        else "a directory"
        if first.is_dir()
        else "a file that rabbit_pin did not write (or that was changed since)"
    )
    more = f" (and {len(names) - 1} more: {', '.join(names[1:])})" if len(names) > 1 else ""
    return (
        f"{first}: is {kind}{more}; {doing} would replace it, so nothing was done: move it "
        "away or choose another output"
    )


# ------------------------------------------------------------------ kinds of folders
def folder_kind(folder: Path) -> str | None:
    """``"sweep"`` (:data:`SWEEP_FILES`), ``"sweep point"`` (``SWEEP/points/<key>``),
    ``"step"`` (a manifest, a ``solution.json`` or ``solution.failed.json``) or None."""
    folder = Path(folder)
    if any(os.path.lexists(folder / n) for n in SWEEP_FILES):
        return "sweep"
    if folder.parent.name == "points" and folder_kind(folder.parent.parent) == "sweep":
        return "sweep point"
    if any(os.path.lexists(folder / n) for n in (MANIFEST_NAME, "solution.json", FAILED_NAME)):
        return "step"
    return None


def check_kind(folder: str | os.PathLike, kind: str, command: str) -> None:
    """Refuse to write a ``kind`` ("step" or "sweep") of files into a folder of the other
    kind.

    Raises
    ------
    OutputError
        In one line, naming the folder, what it holds and what was asked.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return
    found = folder_kind(folder)
    if kind == "step" and found == "sweep":
        marker = next(n for n in SWEEP_FILES if os.path.lexists(folder / n))
        raise OutputError(
            f"{folder}: holds a sweep ({marker}); {command} would mix a step run's files with "
            "the sweep's; choose another -o"
        )
    if kind == "step" and found == "sweep point":
        raise OutputError(
            f"{folder}: is a point of the sweep in {folder.parent.parent}; {command} would "
            "replace the sweep's solution of that point; choose another -o"
        )
    if kind == "sweep" and found == "step":
        marker = next(
            n for n in ("solution.json", FAILED_NAME, MANIFEST_NAME) if os.path.lexists(folder / n)
        )
        raise OutputError(
            f"{folder}: holds a step run ({marker}); {command} would mix a sweep's files with "
            "the run's; choose another -o"
        )


# ------------------------------------------------------------------ one file of a run folder
def _guarded(path: Path) -> bool:
    """Whether writing ``path`` is subject to the ownership rule (module docstring)."""
    if path.parent.name.startswith(STAGE_PREFIX):  # a run's staging folder: its commit records
        return False
    return path.name in RUN_FILES or folder_kind(path.parent) == "step"


def check_replaceable(path: str | os.PathLike, command: str) -> None:
    """Refuse, before any work, an output ``path`` that would replace a file the package did
    not write (where the ownership rule applies: the module docstring), or go into a sweep's
    folder.

    Raises
    ------
    OutputError
        In one line, naming the file.
    """
    path = Path(path)
    if not _guarded(path):
        return
    if folder_kind(path.parent) == "sweep":
        check_kind(path.parent, "step", command)
    if os.path.lexists(path) and not is_ours(path, read_manifest(path.parent)):
        raise OutputError(foreign_message(path.parent, [path.name], command))


def record_files(folder: Path, paths: list[Path], command: str) -> None:
    """Add files just written into ``folder`` to its manifest (created if missing, adopting
    an older version's files first). Call it holding the folder's lock."""
    folder = Path(folder)
    manifest = read_manifest(folder)
    if manifest is None:
        legacy = legacy_run(folder)
        files = {
            n: file_digest(folder / n)
            for n in RUN_FILES
            if is_ours(folder / n, None, legacy) and folder / n not in paths
        }
    else:
        files = {n: e for n, e in manifest["files"].items() if regular_file(folder / n)}
    for p in paths:
        files[Path(p).name] = {**file_digest(Path(p)), "by": command}
    write_manifest(folder, files)


@contextlib.contextmanager
def owned_output(path: str | os.PathLike, command: str) -> Iterator[Path]:
    """Write one file of a run folder (a follow-up: report, simulation, replay, a saved
    solution) inside the block: under the folder's lock, refusing to replace a file that is
    not the package's (:func:`check_replaceable`), and recorded in the manifest afterwards.
    Outside the rule (any other explicitly named file) the block just runs."""
    path = Path(path)
    if not _guarded(path):
        yield path
        return
    check_replaceable(path, command)  # a refusal leaves the folder as it was (no lock file)
    with locked_directory(path.parent, command):
        check_replaceable(path, command)
        yield path
        if regular_file(path):
            record_files(path.parent, [path], command)


def replace_owned(path: str | os.PathLike, write: Callable[[Path], object], command: str) -> Path:
    """:func:`replace_with` inside :func:`owned_output`."""
    with owned_output(path, command) as p:
        return replace_with(p, write)
