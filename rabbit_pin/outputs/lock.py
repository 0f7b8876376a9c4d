"""One writer per folder (``DIR/.lock``) and the staging folders of runs whose process is
gone (see :mod:`rabbit_pin.outputs`)."""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import time
from collections.abc import Iterator
from pathlib import Path

from ..errors import OutputError

#: The lock file of a run or sweep folder.
LOCK_NAME = ".lock"
#: How long a writer waits for the lock of a process that is gone (its children may hold it
#: until they have died with it) [s].
LOCK_GRACE = 10.0
#: Staging folders: ``.run-<pid>-<start token>-<random>``.
STAGE_PREFIX = ".run-"
#: A staging folder of an older version (no owner in its name) is removed after this [s].
LEGACY_STAGE_AGE = 3600.0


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
        try:  # the holder's note, for the message of a second writer: the lock is the flock
            fh.seek(0)
            fh.truncate()
            fh.write(f"{command} pid {os.getpid()}\n")
            fh.flush()
        except OSError:  # a full disk: the write it guards will say so itself
            pass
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
