"""Where results go: output paths checked before any work, one run per directory, nothing of
the user's replaced, written atomically.

Every entry point that writes checks its output paths first (:func:`check_output_dir`,
:func:`check_output_file`), so a bad ``-o`` fails in one line before a solve, a simulation or a
sweep, not as a traceback after it.

**One run per directory.** A step's output directory holds the files of one run
(:data:`RUN_FILES`). A run writes them into a hidden staging folder inside it
(:class:`RunDirectory`); only when they are all written are they moved in (``os.replace``, each
atomic), after the files of the previous run that the new one does not write are removed (a
``simulation.json`` of the old solution included). An interrupted run leaves the directory as
it was. A run that did not succeed never replaces an earlier success: it is written beside it
as ``solution.failed.json`` (alone, no figures), and the successful run stays intact; a later
success removes it.

**Only the package's own files are replaced.** Each run folder has a manifest,
``.rabbit_pin-run.json`` (:data:`MANIFEST_NAME`): every file the package wrote there, with its
size, SHA-256 and the command that wrote it, and the package version. It is written
atomically with the run (during the moves it lists the old and the new versions, so a run
killed halfway leaves files that still count as the package's). The follow-up writers
(``report``, ``simulate``, ``view --html``, :meth:`Solution.save <rabbit_pin.Solution.save>`)
add their files to it (:func:`owned_output`). A file is the package's when the manifest lists
it with its current size and hash; one the user created, or edited since, is not, and a run
that would replace or remove it **refuses before any work**, in one line naming the file
(the user moves it away or chooses another ``-o``). The same holds for a symlink or a folder
where a run file would go. Which files are guarded: every file of a run folder (one with a
manifest or a ``solution.json``), and anywhere a file named like one of :data:`RUN_FILES`;
any other file named explicitly (``--html FILE`` outside a run folder) is replaced as asked.

A folder written by a version without a manifest: a ``solution.json`` (or
``solution.failed.json``) with the package's format marker makes it a run folder of the
package, and beside it each run file counts as the package's if it looks like what the
package writes (a JSON file with its format marker, a Matplotlib PNG, a page titled
``rabbit_pin``); anything else is the user's. The first writer to record a file there adopts
those files into a new manifest.

**Kinds of folders.** A step-run folder (manifest, ``solution.json``) and a sweep folder
(:data:`SWEEP_FILES`, e.g. ``rows.jsonl``) are never written into each other, nor a step run
into a sweep's point folder (:func:`check_kind`), refused in one line before any work.

**One writer at a time.** A run holds ``DIR/.lock`` (``fcntl.flock``, :func:`locked_directory`,
the lock sweeps take too) from its checks to its commit, and a follow-up writer while it writes
and records its file: a second ``climb -o same`` is refused at once instead of both
"succeeding". A run's staging folder is named after its process (pid and start time, read from
``/proc``); the next run removes those whose process is gone (and, under the lock, staging
folders of versions that did not name them, once an hour old), never a live one.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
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
#: The manifest of a run folder: what the package wrote there.
MANIFEST_NAME = ".rabbit_pin-run.json"
MANIFEST_FORMAT = "rabbit_pin.run/1"
#: Files that make a folder a sweep's.
SWEEP_FILES = ("rows.jsonl", "sweep.json", "atlas.csv", "refined.jsonl")
#: The lock file of a run or sweep folder.
LOCK_NAME = ".lock"
#: How long a writer waits for the lock of a process that is gone (its children may hold it
#: until they have died with it) [s].
LOCK_GRACE = 10.0
#: Staging folders: ``.run-<pid>-<start token>-<random>``.
STAGE_PREFIX = ".run-"
#: A staging folder of an older version (no owner in its name) is removed after this [s].
LEGACY_STAGE_AGE = 3600.0
#: The format markers of the package's JSON files (legacy ownership).
JSON_FORMATS = {
    "solution.json": "rabbit_pin.solution/",
    "solution.failed.json": "rabbit_pin.solution/",
    "simulation.json": "rabbit_pin.simulation/",
}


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


# ------------------------------------------------------------------ what the package wrote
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
    try:
        from . import __version__
    except ImportError:  # pragma: no cover - only while the package itself is importing
        return "unknown"
    return __version__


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


def _write_manifest(folder: Path, files: dict, pending: dict | None = None) -> None:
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


def _legacy_run(folder: Path) -> bool:
    """A folder of an older version: a solution of the package, no manifest."""
    return any(
        _regular(folder / n) and _json_format(folder / n).startswith(JSON_FORMATS[n])
        for n in ("solution.json", FAILED_NAME)
    )


def _regular(path: Path) -> bool:
    return path.is_file() and not path.is_symlink()


def is_ours(path: Path, manifest: dict | None, legacy: bool | None = None) -> bool:
    """Whether the existing ``path`` is a file the package wrote and nobody changed since:
    listed in its folder's ``manifest`` with its current size and hash (or, without a
    manifest, in a ``legacy`` run folder and looking like the package's)."""
    path = Path(path)
    if not _regular(path):
        return False
    if manifest is None:
        if legacy is None:
            legacy = _legacy_run(path.parent)
        return legacy and _looks_written_by_package(path)
    known = [m.get(path.name) for m in (manifest["files"], manifest["pending"])]
    known = [e for e in known if e is not None]
    if not any(e["size"] == path.stat().st_size for e in known):
        return False
    digest = file_digest(path)["sha256"]
    return any(e["sha256"] == digest for e in known)


def _foreign_message(folder: Path, names: list[str], doing: str) -> str:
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


# ------------------------------------------------------------------ the lock and the owners
def start_token(pid: int) -> str:
    """What tells process ``pid`` from a later one with the same pid: its start time (clock
    ticks since boot, ``/proc/<pid>/stat``), or ``"x"`` where it cannot be read."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            stat = fh.read().decode("ascii", "replace")
        return stat[stat.rindex(")") + 2 :].split()[19]
    except (OSError, ValueError, IndexError):
        return "x"


def process_alive(pid: int, token: str = "x") -> bool:
    """Whether process ``pid`` runs, and (with a ``token`` of :func:`start_token`) is the one
    that had that token."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    except (OverflowError, ValueError):
        return False
    if token == "x":
        return True
    now = start_token(pid)
    return now == "x" or now == token


_HOLDER = re.compile(r"^(?:(\S+) )?pid (\d+)")


def _holder(text: str) -> tuple[str, int | None]:
    m = _HOLDER.match(text.strip())
    if m is None:
        return "run", None
    return m.group(1) or "run", int(m.group(2))


@contextlib.contextmanager
def locked_directory(
    folder: str | os.PathLike, command: str, error: type[Exception] = OutputError
) -> Iterator[None]:
    """Hold ``folder/.lock`` (``fcntl.flock``) while the block runs: a second writer into the
    same folder (another run, a sweep, a follow-up writing its file) is refused at once, in one
    line, instead of both "succeeding". The lock file says who holds it (``<command> pid N``).
    Not re-entrant (a second hold in the same process is refused too); no lock where
    ``fcntl`` does not exist.

    Raises
    ------
    error
        ("another <command> (pid N) is running into this directory"), or OutputError if the
        lock file cannot be opened.
    """
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    folder = Path(folder)
    path = folder / LOCK_NAME
    try:
        if path.is_symlink() or (path.exists() and not path.is_file()):
            raise OSError(f"{path.name} is not a regular file")
        fh = open(path, "a+")
    except OSError as exc:
        raise OutputError(f"{path}: cannot open the lock file ({exc})") from None
    try:
        deadline = time.monotonic() + LOCK_GRACE
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                fh.seek(0)
                kind, pid = _holder(fh.read())
                # a killed process's children hold the lock until they have died with it
                if pid is None or process_alive(pid) or time.monotonic() > deadline:
                    who = f"{kind} (pid {pid})" if pid is not None else "rabbit-pin process"
                    raise error(
                        f"{folder}: another {who} is running into this directory; wait for it "
                        "or choose another -o"
                    ) from None
                time.sleep(0.1)
        fh.seek(0)
        fh.truncate()
        fh.write(f"{command} pid {os.getpid()}\n")
        fh.flush()
        yield
    finally:
        fh.close()


def remove_stale_stages(folder: Path) -> list[Path]:
    """Remove the staging folders in ``folder`` whose process is gone (call it holding the
    folder's lock); returns them. A live one is never removed."""
    removed = []
    pattern = re.compile(rf"^{re.escape(STAGE_PREFIX)}(\d+)-(\w+)-")
    for p in Path(folder).iterdir():
        if not p.name.startswith(STAGE_PREFIX) or p.is_symlink() or not p.is_dir():
            continue
        m = pattern.match(p.name)
        if m is not None:
            stale = not process_alive(int(m.group(1)), m.group(2))
        else:  # an older version's: no owner in its name, no lock taken
            try:
                stale = time.time() - p.stat().st_mtime > LEGACY_STAGE_AGE
            except OSError:
                stale = False
        if stale:
            shutil.rmtree(p, ignore_errors=True)
            removed.append(p)
    return removed


def _succeeded(path: Path) -> bool:
    try:
        d = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return False
    return isinstance(d, dict) and d.get("success") is True


# ------------------------------------------------------------------ a step run
class RunDirectory:
    """The output directory of one step run (see the module docstring).

    Use as a context manager: entering takes the folder's lock, removes stale staging folders
    and refuses (:class:`OutputError`, before any work) a folder holding a file the run might
    replace that is not the package's; files go to :meth:`file` (the staging folder),
    :meth:`commit` moves them in; leaving the block without a commit (an error, Ctrl-C)
    removes them.
    """

    def __init__(self, path: str | os.PathLike, command: str = "the run") -> None:
        self.path = check_output_dir(path, "the run's files")
        self.command = command
        check_kind(self.path, "step", command)
        self.stage: Path | None = None
        self._lock: contextlib.AbstractContextManager | None = None

    def _check_previous(self) -> None:
        foreign = self._foreign(self._previous())
        if foreign:
            raise OutputError(_foreign_message(self.path, foreign, self.command))

    def __enter__(self) -> RunDirectory:
        self._check_previous()  # a refusal leaves the folder as it was (no lock file made)
        self._lock = locked_directory(self.path, self.command)
        self._lock.__enter__()
        try:
            check_kind(self.path, "step", self.command)
            remove_stale_stages(self.path)
            self._check_previous()  # again, now that no other run can change the folder
            token = start_token(os.getpid())
            self.stage = Path(
                tempfile.mkdtemp(dir=self.path, prefix=f"{STAGE_PREFIX}{os.getpid()}-{token}-")
            )
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(self, *exc) -> None:
        try:
            self.discard()
        finally:
            self._release()

    def _release(self) -> None:
        if self._lock is not None:
            lock, self._lock = self._lock, None
            lock.__exit__(None, None, None)

    def _previous(self) -> list[str]:
        """The names of the earlier run's files here: the run files and what the manifest
        lists (that exist)."""
        manifest = read_manifest(self.path)
        listed = [] if manifest is None else list(manifest["files"])
        names = dict.fromkeys([*RUN_FILES, *listed])
        own = (MANIFEST_NAME, LOCK_NAME)
        return [
            n
            for n in names
            if n not in own and not n.startswith(STAGE_PREFIX) and os.path.lexists(self.path / n)
        ]

    def _foreign(self, names: list[str]) -> list[str]:
        manifest = read_manifest(self.path)
        legacy = _legacy_run(self.path) if manifest is None else None
        return [
            n
            for n in names
            if os.path.lexists(self.path / n) and not is_ours(self.path / n, manifest, legacy)
        ]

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
        ``solution.failed.json``.

        Raises
        ------
        OutputError
            A file it would replace or remove was changed by someone else during the run:
            nothing is replaced, and the run's files are kept in a visible folder beside them.
        """
        if self.stage is None:
            return []
        staged = sorted(p for p in self.stage.iterdir() if _regular(p))
        staged = [p for p in staged if p.name != MANIFEST_NAME]
        previous = self._previous()
        if not success and self.has_success:
            src = self.stage / "solution.json"
            moves = [(src, FAILED_NAME)] if src.exists() else []
            removes: list[str] = []
        else:
            # solution.json last: a reader that sees it sees the run's other files too
            staged.sort(key=lambda p: p.name == "solution.json")
            moves = [(p, p.name) for p in staged]
            removes = [n for n in previous if n not in {p.name for p in staged}]
        foreign = self._foreign([name for _, name in moves] + removes)
        if foreign:
            kept = self._keep_stage()
            raise OutputError(
                _foreign_message(self.path, foreign, f"{self.command}'s commit").replace(
                    "so nothing was done", f"so nothing was replaced (this run's files: {kept})"
                )
            )
        manifest = read_manifest(self.path)
        files = {} if manifest is None else dict(manifest["files"])
        if manifest is None:  # adopt an older version's files
            files = {n: file_digest(self.path / n) for n in previous}
        new = {name: {**file_digest(src), "by": self.command} for src, name in moves}
        kept_files = {n: e for n, e in files.items() if n not in new and n not in removes}
        _write_manifest(self.path, files, pending=new)
        out = []
        for src, name in moves:
            os.replace(src, self.path / name)
            out.append(self.path / name)
        for name in removes:
            with contextlib.suppress(FileNotFoundError):
                (self.path / name).unlink()
        kept_files = {n: e for n, e in kept_files.items() if _regular(self.path / n)}
        _write_manifest(self.path, {**kept_files, **new})
        self.discard()
        return out

    def _keep_stage(self) -> Path:
        """Move the staging folder to a visible one beside the run's files (a commit that
        cannot replace them)."""
        kept = self.path / f"rabbit_pin-unsaved-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}"
        os.replace(self.stage, kept)
        self.stage = None
        return kept

    def discard(self) -> None:
        if self.stage is not None:
            shutil.rmtree(self.stage, ignore_errors=True)
            self.stage = None


# ------------------------------------------------------------------ one file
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
        raise OutputError(_foreign_message(path.parent, [path.name], command))


def record_files(folder: Path, paths: list[Path], command: str) -> None:
    """Add files just written into ``folder`` to its manifest (created if missing, adopting
    an older version's files first). Call it holding the folder's lock."""
    folder = Path(folder)
    manifest = read_manifest(folder)
    if manifest is None:
        legacy = _legacy_run(folder)
        files = {
            n: file_digest(folder / n)
            for n in RUN_FILES
            if is_ours(folder / n, None, legacy) and folder / n not in paths
        }
    else:
        files = {n: e for n, e in manifest["files"].items() if _regular(folder / n)}
    for p in paths:
        files[Path(p).name] = {**file_digest(Path(p)), "by": command}
    _write_manifest(folder, files)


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
        if _regular(path):
            record_files(path.parent, [path], command)


def replace_owned(path: str | os.PathLike, write: Callable[[Path], object], command: str) -> Path:
    """:func:`replace_with` inside :func:`owned_output`."""
    with owned_output(path, command) as p:
        return replace_with(p, write)
