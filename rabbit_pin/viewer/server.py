"""The viewer's private Meshcat server process: start it on 127.0.0.1, wait for its URLs,
stop it (see :mod:`rabbit_pin.viewer.meshcat_server` for the program itself)."""

from __future__ import annotations

import contextlib
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import IO

import numpy as np

from ..errors import InvalidArgumentError, ViewerError

#: The only address the viewer's Meshcat server binds (HTTP/websocket and ZeroMQ).
SERVER_HOST = "127.0.0.1"
#: The server program, run as a script (so the child does not import the whole package).
SERVER_SCRIPT = Path(__file__).with_name("meshcat_server.py")


def check_port(name: str, value: int | None) -> None:
    is_int = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    if value is not None and not (is_int and 0 <= value <= 65535):
        raise InvalidArgumentError(f"{name}={value!r}; expected a TCP port in 0..65535")


def launch_server(port: int | None, zmq_port: int | None) -> tuple[subprocess.Popen, IO[bytes]]:
    """Start the Meshcat server process on 127.0.0.1; returns (process, its stderr file)."""
    check_port("port", port)
    check_port("zmq_port", zmq_port)
    err = tempfile.TemporaryFile()
    args = [
        sys.executable,
        "-u",
        str(SERVER_SCRIPT),
        SERVER_HOST,
        str(port or 0),
        str(zmq_port or 0),
        str(os.getpid()),
    ]
    try:
        # a session of its own: a Ctrl-C in the terminal reaches only us, and close() stops it
        proc = subprocess.Popen(
            args,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=err,
            start_new_session=True,
        )
    except OSError as exc:
        err.close()
        raise ViewerError(f"could not start the Meshcat server ({sys.executable}): {exc}") from None
    return proc, err


def wait_server(
    proc: subprocess.Popen, err: IO[bytes], port: int | None, timeout: float
) -> tuple[str, str]:
    """Wait for the server to print its URLs; returns (zmq url, web url).

    Raises ViewerError (with the end of the server's error output) if it exits or stays silent.
    """
    lines: queue.Queue[str] = queue.Queue()

    def reader() -> None:
        assert proc.stdout is not None
        with contextlib.suppress(OSError, ValueError):
            for raw in proc.stdout:
                lines.put(raw.decode("utf-8", "replace").strip())

    threading.Thread(target=reader, daemon=True).start()
    urls: dict[str, str] = {}
    deadline = time.monotonic() + timeout
    while len(urls) < 2:
        try:
            line = lines.get(timeout=max(0.0, min(0.1, deadline - time.monotonic())))
        except queue.Empty:
            line = None
        if line is not None and "=" in line:
            key, value = line.split("=", 1)
            if key in ("zmq_url", "web_url"):
                urls[key] = value
            continue
        if proc.poll() is not None or time.monotonic() > deadline:
            code = proc.poll()
            where = f"{SERVER_HOST}:{port}" if port else SERVER_HOST
            why = (
                f"exited with code {code}"
                if code is not None
                else f"did not report its URL within {timeout:g} s"
            )
            raise ViewerError(f"the Meshcat server on {where} {why}: {tail(err)}")
    return urls["zmq_url"], urls["web_url"]


def tail(err: IO[bytes], lines: int = 1) -> str:
    try:
        err.seek(0)
        text = err.read().decode("utf-8", "replace").strip().splitlines()
    except (OSError, ValueError):
        return "(no error output)"
    return " | ".join(text[-lines:]) if text else "(no error output)"


#: How long :func:`stop_process` waits for a killed server to be reaped [s].
KILL_WAIT = 60.0


def stop_process(proc: subprocess.Popen, err: IO[bytes] | None = None) -> None:
    """Terminate the server process (then kill it) and reap it; safe to call twice."""
    if proc.poll() is None:
        with contextlib.suppress(OSError):
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(OSError):
                proc.kill()
            try:  # a killed process is reaped at once on an idle machine; seen > 5 s at load 5
                proc.wait(timeout=KILL_WAIT)
            except subprocess.TimeoutExpired:  # not a traceback out of close(): say it, go on
                print(f"rabbit-pin: the Meshcat server (pid {proc.pid}) was killed but has not "
                      f"exited after {KILL_WAIT:g} s", file=sys.stderr)  # fmt: skip
    if proc.stdout is not None:
        with contextlib.suppress(OSError):
            proc.stdout.close()
    if err is not None:
        with contextlib.suppress(OSError):
            err.close()
