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

from .lock import (
    LOCK_GRACE,
    LOCK_NAME,
    STAGE_PREFIX,
    locked_directory,
    process_alive,
    remove_stale_stages,
    start_token,
)
from .manifest import (
    FAILED_NAME,
    MANIFEST_NAME,
    RUN_FILES,
    SWEEP_FILES,
    check_kind,
    check_replaceable,
    file_digest,
    folder_kind,
    is_ours,
    owned_output,
    read_manifest,
    record_files,
    replace_owned,
)
from .paths import FILE_SUFFIXES, check_output_dir, check_output_file, replace_with
from .run import RunDirectory

__all__ = [
    "FAILED_NAME",
    "FILE_SUFFIXES",
    "LOCK_GRACE",
    "LOCK_NAME",
    "MANIFEST_NAME",
    "RUN_FILES",
    "STAGE_PREFIX",
    "SWEEP_FILES",
    "RunDirectory",
    "check_kind",
    "check_output_dir",
    "check_output_file",
    "check_replaceable",
    "file_digest",
    "folder_kind",
    "is_ours",
    "locked_directory",
    "owned_output",
    "process_alive",
    "read_manifest",
    "record_files",
    "remove_stale_stages",
    "replace_owned",
    "replace_with",
    "start_token",
]
