"""A one-line progress bar with true counts and an ETA, for the command line's long runs
(the multi-start, a simulation, a sweep); silent when disabled (``--quiet``)."""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--"
    return f"{int(seconds // 60)}m{int(seconds % 60):02d}s"


class ProgressBar:
    """``label [#####.....] done/total (extra), ETA 0m12s`` on one line of ``stream``.

    The ETA is the mean time per finished item times the items left; the line ends when
    ``done == total`` (or on :meth:`close`).
    """

    WIDTH = 30

    def __init__(self, total: int, label: str, stream: TextIO | None = None, enabled=True):
        self.total, self.label = int(total), label
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.started = time.perf_counter()
        self.open = False

    def update(self, done: int, extra: str = "") -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.started
        eta = elapsed / done * (self.total - done) if done else float("nan")
        fill = int(self.WIDTH * done / max(self.total, 1))
        more = f" ({extra})" if extra else ""
        self.stream.write(
            f"\r{self.label} [{'#' * fill}{'.' * (self.WIDTH - fill)}] {done}/{self.total}"
            f"{more}, ETA {_clock(eta)} "
        )
        self.open = True
        if done >= self.total:
            self.close()
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.open:
            self.stream.write("\n")
            self.stream.flush()
            self.open = False
