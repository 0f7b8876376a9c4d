"""A step run's folder: checked, locked, staged and committed (see :mod:`rabbit_pin.outputs`)."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from ..errors import OutputError
from .lock import LOCK_NAME, STAGE_PREFIX, locked_directory, remove_stale_stages, start_token
from .manifest import (
    FAILED_NAME,
    MANIFEST_NAME,
    RUN_FILES,
    check_kind,
    file_digest,
    foreign_message,
    is_ours,
    legacy_run,
    read_manifest,
    regular_file,
    write_manifest,
)
from .paths import check_output_dir


def _succeeded(path: Path) -> bool:
    try:
        d = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return False
    return isinstance(d, dict) and d.get("success") is True


class RunDirectory:
    """The output directory of one step run (see the module docstring).

    Use as a context manager: entering takes the folder's lock, removes stale staging folders
    and refuses (:class:`OutputError`, before any work) a folder holding a file the run might
    replace that is not the package's; files go to :meth:`file` (the staging folder),
    :meth:`commit` moves them in; leaving the block without a commit (an error, Ctrl-C)
    removes them.
    """

    def __init__(self, path: str | os.PathLike, command: str = "the run") -> None:
        self._new = not os.path.lexists(path)  # made here: an unfinished run removes it again
        self.path = check_output_dir(path, "the run's files")
        self.command = command
        check_kind(self.path, "step", command)
        self.stage: Path | None = None
        self._lock: contextlib.AbstractContextManager | None = None

    def _check_previous(self) -> None:
        foreign = self._foreign(self._previous())
        if foreign:
            raise OutputError(foreign_message(self.path, foreign, self.command))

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
        if exc[0] is not None and self._new:  # a refused or interrupted run into a new folder
            with contextlib.suppress(OSError):
                (self.path / LOCK_NAME).unlink(missing_ok=True)
                self.path.rmdir()  # only if nothing else is there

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
        legacy = legacy_run(self.path) if manifest is None else None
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
        try:
            return self._commit(success)
        except OSError as exc:  # the folder removed or made read-only during the run
            raise OutputError(
                f"{self.path}: cannot move this run's files in ({exc.strerror or exc}); the "
                "folder changed during the run"
            ) from None

    def _commit(self, success: bool) -> list[Path]:
        staged = sorted(p for p in self.stage.iterdir() if regular_file(p))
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
                foreign_message(self.path, foreign, f"{self.command}'s commit").replace(
                    "so nothing was done", f"so nothing was replaced (this run's files: {kept})"
                )
            )
        manifest = read_manifest(self.path)
        files = {} if manifest is None else dict(manifest["files"])
        if manifest is None:  # adopt an older version's files
            files = {n: file_digest(self.path / n) for n in previous}
        new = {name: {**file_digest(src), "by": self.command} for src, name in moves}
        kept_files = {n: e for n, e in files.items() if n not in new and n not in removes}
        write_manifest(self.path, files, pending=new)
        out = []
        for src, name in moves:
            os.replace(src, self.path / name)
            out.append(self.path / name)
        for name in removes:
            with contextlib.suppress(FileNotFoundError):
                (self.path / name).unlink()
        kept_files = {n: e for n, e in kept_files.items() if regular_file(self.path / n)}
        write_manifest(self.path, {**kept_files, **new})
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
