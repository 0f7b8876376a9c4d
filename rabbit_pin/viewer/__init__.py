"""Browser replay of biped motions with Meshcat, on 127.0.0.1 only: frames, the local server,
the :class:`Viewer`, and the two things the command line does with them."""

from .frames import (
    DEFAULT_STEPS,
    MAX_STEPS,
    chain_steps,
    check_steps,
    foot_paths,
    simulation_frames,
    stair_range,
    step_stances,
    trajectory_frames,
)
from .replay import serve_replay, write_replay_html
from .server import SERVER_HOST
from .viewer import Viewer

__all__ = [
    "DEFAULT_STEPS",
    "MAX_STEPS",
    "SERVER_HOST",
    "Viewer",
    "chain_steps",
    "check_steps",
    "foot_paths",
    "serve_replay",
    "simulation_frames",
    "stair_range",
    "step_stances",
    "trajectory_frames",
    "write_replay_html",
]
