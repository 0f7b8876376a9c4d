"""Processes that end with their parent: the initializer of every local process pool.

A process pool's workers outlive a parent killed by SIGKILL (``kill -9``, the OOM killer): they
go on solving for nobody. :func:`die_with_parent` ties a worker to its parent:
PR_SET_PDEATHSIG on Linux, and a watchdog thread polling ``os.getppid()`` elsewhere (and for a
parent that dies while the initializer runs). Use it as
``ProcessPoolExecutor(..., initializer=die_with_parent)``.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

#: Seconds between the watchdog's checks that the parent process is alive.
WATCHDOG_PERIOD = 1.0
#: prctl option: the signal the kernel sends this process when its parent dies (Linux).
PR_SET_PDEATHSIG = 1


def die_with_parent() -> None:
    """Make this (worker) process end when its parent does: PR_SET_PDEATHSIG on Linux, and a
    daemon thread polling os.getppid() (other systems, and a parent that dies while this
    runs). The ``initializer`` of the sweep's ``ProcessPoolExecutor``.
    """
    parent = os.getppid()
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the watchdog alone
            pass

    def watch() -> None:
        while True:
            time.sleep(WATCHDOG_PERIOD)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="rabbit-pin-parent-watchdog", daemon=True).start()
