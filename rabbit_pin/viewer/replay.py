"""What the command line does with a viewer: an offline HTML replay, or a live one."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import IO

from numpy.typing import ArrayLike

from ..model import Biped
from .frames import DEFAULT_STEPS, chain_steps
from .viewer import Viewer


def write_replay_html(
    robot: Biped,
    t: ArrayLike,
    q: ArrayLike,
    stance: str = "left",
    rise: float = 0.2,
    tread: float = 0.4,
    steps: int = DEFAULT_STEPS,
    path: str | os.PathLike[str] = "replay.html",
    fps: float = 30.0,
    foot_offset: float = 0.0,
) -> Path:
    """Write one HTML file that replays the step chained ``steps`` times, looping, offline.

    Starts a private Meshcat server on 127.0.0.1 for the time it takes to build the page and
    stops it before returning. Returns the path written.
    """
    from ..outputs import check_output_file

    times, frames = chain_steps(robot, t, q, stance, rise, tread, steps)  # check before starting
    check_output_file(path, "the replay")
    with Viewer(robot) as v:
        v.set_scene(frames, rise, tread, foot_offset)
        v.record(times, frames, fps=fps, loop=True)
        return v.write_html(path)


def serve_replay(
    robot: Biped,
    t: ArrayLike,
    q: ArrayLike,
    stance: str = "left",
    rise: float = 0.2,
    tread: float = 0.4,
    steps: int = DEFAULT_STEPS,
    port: int | None = None,
    speed: float = 1.0,
    loops: int | None = None,
    out: IO[str] | None = None,
    foot_offset: float = 0.0,
) -> None:
    """Serve a live replay on 127.0.0.1: print the URL, loop the motion until Ctrl-C (or
    ``loops`` passes), then stop the server.

    A KeyboardInterrupt ends the replay normally (this function returns); the server process is
    terminated in every case.
    """
    out = sys.stdout if out is None else out
    times, frames = chain_steps(robot, t, q, stance, rise, tread, steps)
    with Viewer(robot, port=port) as v:
        v.set_scene(frames, rise, tread, foot_offset)
        print(f"Meshcat replay at {v.url}  (Ctrl-C to stop)", file=out, flush=True)
        try:
            v.play(times, frames, loop=True, realtime=True, speed=speed, loops=loops)
        except KeyboardInterrupt:
            print("stopping the Meshcat server", file=out, flush=True)
