"""Browser replay of biped motions with Meshcat: a live viewer and a self-contained HTML file.

A motion is replayed as Pinocchio configurations ``q_pin`` (``x, z, pitch, joint angles``, see
:mod:`rabbit_pin.robot`) over time. Two ways to get them:

- :func:`chain_steps` repeats one solved single-support step K times up a flight of stairs,
  relabeling the legs at every step (CONVENTIONS.md: the stance foot of step k is at world
  ``(k * tread, k * rise)``, and each step swaps the stance leg);
- :func:`trajectory_frames` converts any trajectory in paper coordinates, with the stance leg and
  the world position of the stance foot given per sample (e.g. a simulator's output).

The scene is the robot drawn from its URDF visuals (Pinocchio's ``MeshcatVisualizer``), the stairs
as boxes and the path of each foot as a line. :class:`Viewer` owns a Meshcat server bound to
127.0.0.1 only (the stock ``meshcat.Visualizer()`` and ``meshcat-server`` listen on every
interface) and terminates it on :meth:`Viewer.close`. :func:`serve_replay` (live, until Ctrl-C)
and :func:`write_replay_html` (one HTML file that plays with no network) are what the command
line calls.
"""

from __future__ import annotations

import contextlib
import io
import math
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .errors import InvalidArgumentError, RabbitPinError
from .model import STANCES, check_stance, load_rabbit, other_leg
from .model.coordinates import as_samples

if TYPE_CHECKING:
    from .model import Biped

__all__ = [
    "SERVER_HOST",
    "Viewer",
    "ViewerError",
    "chain_steps",
    "foot_paths",
    "serve_replay",
    "stair_range",
    "step_stances",
    "trajectory_frames",
    "write_replay_html",
]

#: The only address the viewer's Meshcat server binds (HTTP/websocket and ZeroMQ).
SERVER_HOST = "127.0.0.1"
#: Meshcat path of the robot, the stairs and the foot paths.
ROBOT_NODE = "rabbit"
STAIRS_NODE = "stairs"
PATHS_NODE = "foot_paths"
#: Depth of the stairs along y [m] and their thickness below the lowest tread [m].
STAIR_DEPTH = 0.5
STAIR_BASE = 0.15
#: Thickness of the darker plate that marks each tread [m].
TREAD_PLATE = 0.02
#: Vertical field of view of the camera [deg] (meshcat's default 75 deg distorts a lot).
CAMERA_FOV = 40.0
_STAIR_COLORS = (0xD8CCB8, 0xC8BBA5)
_TREAD_COLOR = 0x7A5C3E
_PATH_COLORS = {"left": 0xD9541A, "right": 0x1A73CC}

# The server run by Viewer in a child process: meshcat's own ZMQ/websocket bridge, but with the
# HTTP server and the ZeroMQ socket bound to the given host only, ports chosen by the OS when 0,
# and an exit when the parent process is gone. argv: host, web port, zmq port, parent pid.
_SERVER_CODE = r"""
import os, sys, warnings
warnings.simplefilter("ignore")
import tornado.httpserver, tornado.ioloop, tornado.netutil
import zmq
from meshcat.servers.tree import SceneTree
from meshcat.servers.zmqserver import ZMQWebSocketBridge


class LocalBridge(ZMQWebSocketBridge):
    def __init__(self, host, port, zmq_port):
        self.host = host
        self.websocket_pool = set()
        self.app = self.make_app()
        self.ioloop = tornado.ioloop.IOLoop.current()
        zmq_url = "tcp://%s:%s" % (host, zmq_port if zmq_port else "*")
        self.zmq_socket, self.zmq_stream, _ = self.setup_zmq(zmq_url)
        self.zmq_url = self.zmq_socket.getsockopt_string(zmq.LAST_ENDPOINT)
        sockets = tornado.netutil.bind_sockets(port, address=host)
        tornado.httpserver.HTTPServer(self.app).add_sockets(sockets)
        self.fileserver_port = sockets[0].getsockname()[1]
        self.web_url = "http://%s:%d/static/" % (host, self.fileserver_port)
        self.tree = SceneTree()


host, port, zmq_port, parent = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
try:
    bridge = LocalBridge(host, port, zmq_port)
except Exception as exc:  # e.g. the port is in use: one line for the parent's error message
    sys.stderr.write("cannot listen on %s: %s: %s\n" % (host, type(exc).__name__, exc))
    sys.exit(1)


def watch_parent():
    if os.getppid() != parent:
        bridge.ioloop.stop()


tornado.ioloop.PeriodicCallback(watch_parent, 1000).start()
print("zmq_url=" + bridge.zmq_url)
print("web_url=" + bridge.web_url, flush=True)
bridge.run()
"""


class ViewerError(RabbitPinError):
    """The Meshcat server could not be started, or stopped answering."""


# ---------------------------------------------------------------------- trajectories
def _check_times(t: ArrayLike, n: int | None = None, strict: bool = False) -> np.ndarray:
    times = np.asarray(t, dtype=float)
    if times.ndim != 1 or times.shape[0] < 1:
        raise InvalidArgumentError(f"t has shape {times.shape}; expected (N,) with N >= 1")
    if n is not None and times.shape[0] != n:
        raise InvalidArgumentError(f"t has {times.shape[0]} samples but q has {n}; expected equal")
    if not np.all(np.isfinite(times)):
        raise InvalidArgumentError("t contains NaN or infinite values")
    dt = np.diff(times)
    if strict and np.any(dt <= 0):
        raise InvalidArgumentError("t is not strictly increasing")
    if np.any(dt < 0):
        raise InvalidArgumentError("t is decreasing somewhere; expected non-decreasing times")
    return times


def step_stances(stance: str, steps: int) -> list[str]:
    """Stance leg of each of ``steps`` consecutive steps, starting with ``stance``."""
    check_stance(stance)
    return [stance if k % 2 == 0 else other_leg(stance) for k in range(steps)]


def trajectory_frames(
    robot: Biped,
    t: ArrayLike,
    q: ArrayLike,
    stance_per_sample: str | Sequence[str],
    foot_per_sample: ArrayLike,
) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio configurations of a trajectory given in paper coordinates.

    Parameters
    ----------
    robot : Biped
    t : (N,) array [s]
        Non-decreasing sample times (an impact may repeat an instant).
    q : (N, 5) array [rad]
        Paper coordinates of each sample, relative to that sample's stance leg.
    stance_per_sample : "left", "right" or sequence of N of them
        The stance leg of each sample.
    foot_per_sample : (2,) or (N, 2) array [m]
        World (x, z) of the stance foot of each sample.

    Returns
    -------
    times : (N,) array [s]
    q_pin : (N, nq) array
        Pinocchio configurations with the stance foot at ``foot_per_sample``.

    Raises
    ------
    InvalidArgumentError
        On shapes that do not match, non-finite values, decreasing times or an unknown stance.
    """
    qs, _ = as_samples(q, "q", 5)
    n = qs.shape[0]
    times = _check_times(t, n)
    if isinstance(stance_per_sample, str):
        stances = np.full(n, check_stance(stance_per_sample), dtype=object)
    else:
        stances = np.asarray(list(stance_per_sample), dtype=object)
        if stances.shape != (n,):
            raise InvalidArgumentError(
                f"stance_per_sample has {stances.shape[0]} entries; expected {n} (one per sample)"
            )
        for s in set(stances.tolist()):
            check_stance(s)
    feet = np.asarray(foot_per_sample, dtype=float)
    if feet.shape == (2,):
        feet = np.broadcast_to(feet, (n, 2))
    if feet.shape != (n, 2):
        raise InvalidArgumentError(
            f"foot_per_sample has shape {feet.shape}; expected (2,) or ({n}, 2)"
        )
    if not np.all(np.isfinite(feet)):
        raise InvalidArgumentError("foot_per_sample contains NaN or infinite values")
    q_pin = np.empty((n, robot.model.nq))
    for s in STANCES:
        mask = stances == s
        if not np.any(mask):
            continue
        # configuration() places the foot at one point: shift each sample's base afterwards
        block = robot.configuration(qs[mask], s, (0.0, 0.0))
        block[:, :2] += feet[mask]
        q_pin[mask] = block
    return times.copy(), q_pin


def chain_steps(
    robot: Biped,
    t: ArrayLike,
    q: ArrayLike,
    stance: str = "left",
    rise: float = 0.2,
    tread: float = 0.4,
    steps: int = 5,
) -> tuple[np.ndarray, np.ndarray]:
    """Repeat one solved single-support step ``steps`` times up (or down) a flight of stairs.

    Step k (k = 0 .. steps-1) plays the same ``q(t)`` in the stance frame of its own stance leg:
    ``stance`` for even k, the other leg for odd k (a periodic step's final posture relabels to
    its initial one), with that stance foot at world ``(k * tread, k * rise)``. Step k runs over
    ``t + k * T``, T = t[-1] - t[0]; the instant shared by two steps (the impact) is kept once,
    as the last sample of step k.

    Parameters
    ----------
    robot : Biped
    t : (N,) array [s]
        Strictly increasing sample times of one step, N >= 2.
    q : (N, 5) array [rad]
        The step in paper coordinates, ``stance`` being the stance leg of the first step.
    stance : "left" or "right"
    rise : float [m]
        Stair rise h (negative for a descent, 0 on level ground).
    tread : float [m]
        Stair tread w > 0: the stance foot advances by w per step.
    steps : int
        Number of steps K >= 1.

    Returns
    -------
    times : (M,) array [s], M = K (N - 1) + 1
    q_pin : (M, nq) array
    """
    qs, _ = as_samples(q, "q", 5)
    n = qs.shape[0]
    times1 = _check_times(t, n, strict=True)
    if n < 2:
        raise InvalidArgumentError("t has one sample; a step needs at least two")
    check_stance(stance)
    if not (math.isfinite(tread) and tread > 0):
        raise InvalidArgumentError(f"tread={tread!r}; expected a finite tread > 0 m")
    if not math.isfinite(rise):
        raise InvalidArgumentError(f"rise={rise!r}; expected a finite rise [m]")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise InvalidArgumentError(f"steps={steps!r}; expected an integer >= 1")
    period = times1[-1] - times1[0]
    ts, qq, stances, feet = [], [], [], []
    for k, s in enumerate(step_stances(stance, int(steps))):
        first = 0 if k == 0 else 1
        ts.append(times1[first:] + k * period)
        qq.append(qs[first:])
        stances.extend([s] * (n - first))
        feet.append(np.tile([k * tread, k * rise], (n - first, 1)))
    return trajectory_frames(
        robot, np.concatenate(ts), np.concatenate(qq), stances, np.concatenate(feet)
    )


def foot_paths(robot: Biped, q_pin: ArrayLike) -> dict[str, np.ndarray]:
    """World (x, y, z) of each foot along a motion: {"left": (M, 3), "right": (M, 3)} [m]."""
    qp, _ = as_samples(q_pin, "q_pin", robot.model.nq)
    model, data = robot.model, robot.model.createData()
    ids = {s: model.getFrameId(robot.legs[s].foot_frame) for s in STANCES}
    out = {s: np.empty((qp.shape[0], 3)) for s in STANCES}
    for i, qi in enumerate(qp):
        pin.forwardKinematics(model, data, qi)
        for s, fid in ids.items():
            out[s][i] = pin.updateFramePlacement(model, data, fid).translation
    return out


def stair_range(robot: Biped, q_pin: ArrayLike, tread: float, margin: int = 1) -> tuple[int, int]:
    """First and last tread index k (tread k centred at x = k * tread) under the feet, +- margin."""
    if not (math.isfinite(tread) and tread > 0):
        raise InvalidArgumentError(f"tread={tread!r}; expected a finite tread > 0 m")
    xs = np.concatenate([p[:, 0] for p in foot_paths(robot, q_pin).values()])
    return (
        int(np.floor(xs.min() / tread + 0.5)) - margin,
        int(np.floor(xs.max() / tread + 0.5)) + margin,
    )


def _resample(times: np.ndarray, frames: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Frames at times[0] + i / fps, plus the final instant (as a fractional frame number)."""
    # at a repeated instant (impact) keep the later sample, so np.interp sees increasing times
    keep = np.append(np.diff(times) > 0, True)
    tk, fk = times[keep], frames[keep]
    duration = tk[-1] - tk[0]
    n = int(np.floor(duration * fps + 1e-9)) + 1
    number = np.arange(n, dtype=float)
    if duration * fps - number[-1] > 1e-6:
        number = np.append(number, duration * fps)
    ts = tk[0] + number / fps
    out = np.column_stack([np.interp(ts, tk, fk[:, j]) for j in range(fk.shape[1])])
    return number, out


# ---------------------------------------------------------------------- server
def _check_port(name: str, value: int | None) -> None:
    is_int = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    if value is not None and not (is_int and 0 <= value <= 65535):
        raise InvalidArgumentError(f"{name}={value!r}; expected a TCP port in 0..65535")


def _launch_server(port: int | None, zmq_port: int | None) -> tuple[subprocess.Popen, IO[bytes]]:
    """Start the Meshcat server process on 127.0.0.1; returns (process, its stderr file)."""
    _check_port("port", port)
    _check_port("zmq_port", zmq_port)
    err = tempfile.TemporaryFile()
    args = [
        sys.executable,
        "-u",
        "-c",
        _SERVER_CODE,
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


def _wait_server(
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
            raise ViewerError(f"the Meshcat server on {where} {why}: {_tail(err)}")
    return urls["zmq_url"], urls["web_url"]


def _tail(err: IO[bytes], lines: int = 1) -> str:
    try:
        err.seek(0)
        text = err.read().decode("utf-8", "replace").strip().splitlines()
    except (OSError, ValueError):
        return "(no error output)"
    return " | ".join(text[-lines:]) if text else "(no error output)"


def _stop_process(proc: subprocess.Popen, err: IO[bytes] | None = None) -> None:
    """Terminate the server process (then kill it) and reap it; safe to call twice."""
    if proc.poll() is None:
        with contextlib.suppress(OSError):
            proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(OSError):
                proc.kill()
            proc.wait(timeout=5.0)
    if proc.stdout is not None:
        with contextlib.suppress(OSError):
            proc.stdout.close()
    if err is not None:
        with contextlib.suppress(OSError):
            err.close()


def _rgb(color: ArrayLike) -> int:
    c = np.clip(np.asarray(color, dtype=float)[:3], 0.0, 1.0)
    return int(c[0] * 255) << 16 | int(c[1] * 255) << 8 | int(c[2] * 255)


# ---------------------------------------------------------------------- viewer
class Viewer:
    """A Meshcat viewer of a biped, with its own server on 127.0.0.1.

    Use it as a context manager (or call :meth:`close`): the server process is terminated on exit.

    Parameters
    ----------
    robot : Biped, optional
        The biped to draw (default: the built-in RABBIT).
    port : int, optional
        TCP port of the web page (default: a free port chosen by the OS).
    zmq_port : int, optional
        TCP port of the ZeroMQ command socket (default: a free port).
    timeout : float [s]
        How long to wait for the server to start, and for each of its answers.

    Attributes
    ----------
    url : str
        The page to open in a browser, ``http://127.0.0.1:PORT/static/``.
    zmq_url : str
    pid : int
        Process id of the server.
    vis : meshcat.Visualizer
        The client, for drawing anything else.

    Raises
    ------
    ViewerError
        When the server cannot start (port in use, meshcat missing) or does not answer.

    Examples
    --------
    >>> with Viewer() as v:                                  # doctest: +SKIP
    ...     print(v.url)                                     # open it in a browser
    ...     times, frames = v.replay(t, q, stance="left", rise=0.2, tread=0.4, steps=5)
    ...     v.write_html("climb.html")                       # the recorded, looping animation
    ...     v.play(times, frames, speed=0.5)                 # or stream it live, slowed down
    """

    def __init__(
        self,
        robot: Biped | None = None,
        port: int | None = None,
        zmq_port: int | None = None,
        timeout: float = 20.0,
    ) -> None:
        if not (math.isfinite(timeout) and timeout > 0):
            raise InvalidArgumentError(f"timeout={timeout!r}; expected seconds > 0")
        self.robot = load_rabbit() if robot is None else robot
        self._closed = False
        self._animated = False
        self._proc, self._err = _launch_server(port, zmq_port)
        self.pid = self._proc.pid
        self._finalizer = weakref.finalize(self, _stop_process, self._proc, self._err)
        try:
            self._connect(port, timeout)  # the imports overlap the server's start-up
        except BaseException:
            self.close()
            raise

    def _connect(self, port: int | None, timeout: float) -> None:
        try:
            import meshcat
            import zmq
            from pinocchio.visualize import MeshcatVisualizer
        except ImportError as exc:
            raise ViewerError(f"the viewer needs meshcat and pinocchio.visualize: {exc}") from None
        self._zmq_again = zmq.Again
        self.zmq_url, self.url = _wait_server(self._proc, self._err, port, timeout)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
                self.vis = meshcat.Visualizer(zmq_url=self.zmq_url)
            sock = self.vis.window.zmq_socket
            sock.setsockopt(zmq.LINGER, 0)
            sock.setsockopt(zmq.RCVTIMEO, int(timeout * 1000))
            sock.setsockopt(zmq.SNDTIMEO, int(timeout * 1000))
            self._viz = MeshcatVisualizer(self.robot.model, None, self.robot.visual_model)
            self._viz.initViewer(viewer=self.vis)
            self._viz.loadViewerModel(rootNodeName=ROBOT_NODE)
            self.vis["/Grid"].set_property("visible", False)
            self.vis["/Axes"].set_property("visible", False)
        except zmq.Again:
            raise ViewerError(f"the Meshcat server at {self.zmq_url} does not answer") from None
        self.display(pin.neutral(self.robot.model))

    # ------------------------------------------------------------------ lifetime
    def __enter__(self) -> Viewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else f"pid {self.pid}"
        return f"Viewer({self.robot.model.name!r}, {self.url}, {state})"

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Disconnect and terminate the server process (waits until it has exited)."""
        if self._closed:
            return
        self._closed = True
        vis = getattr(self, "vis", None)
        if vis is not None:
            with contextlib.suppress(Exception):
                vis.window.zmq_socket.close(linger=0)
        self._finalizer()

    def _check_open(self) -> None:
        if self._closed:
            raise ViewerError("the viewer is closed")
        if self._proc.poll() is not None:
            raise ViewerError(
                f"the Meshcat server (pid {self.pid}) exited with code {self._proc.returncode}: "
                f"{_tail(self._err)}"
            )

    @contextlib.contextmanager
    def _talking(self):
        self._check_open()
        try:
            yield
        except self._zmq_again:
            raise ViewerError(f"the Meshcat server at {self.zmq_url} stopped answering") from None

    # ------------------------------------------------------------------ drawing
    def _as_q_pin(self, q: ArrayLike, stance: str | None, foot: ArrayLike) -> np.ndarray:
        a = np.asarray(q, dtype=float)
        nq = self.robot.model.nq
        if a.shape == (nq,) and stance is None:
            if not np.all(np.isfinite(a)):
                raise InvalidArgumentError("q_pin contains NaN or infinite values")
            return a
        if a.shape == (5,):
            return self.robot.configuration(a, stance or "left", foot)
        raise InvalidArgumentError(
            f"q has shape {a.shape}; expected a Pinocchio configuration ({nq},) (without stance) "
            "or paper coordinates (5,)"
        )

    def display(
        self, q: ArrayLike, stance: str | None = None, foot: ArrayLike = (0.0, 0.0)
    ) -> None:
        """Show one posture (this stops and discards a recorded animation).

        Parameters
        ----------
        q : (nq,) or (5,) array
            A Pinocchio configuration, or paper coordinates q (then ``stance`` and ``foot`` say
            which leg stands where; default the left foot at the origin).
        stance : "left" or "right", optional
        foot : (2,) array [m]
            World (x, z) of the stance foot, for paper coordinates.
        """
        q_pin = self._as_q_pin(q, stance, foot)
        with self._talking():
            if self._animated:
                self.clear_animation()
            self._viz.display(q_pin)

    def draw_stairs(self, rise: float, tread: float, first: int, last: int) -> None:
        """Draw treads k = first..last as boxes.

        Tread k covers x in [(k - 1/2) w, (k + 1/2) w] with its top at z = k h (CONVENTIONS.md),
        solid down to below the lowest tread, so the risers are the boxes' faces at
        x = (k +- 1/2) w. The stairs span y in [-STAIR_DEPTH / 2, STAIR_DEPTH / 2].
        """
        if not (math.isfinite(tread) and tread > 0):
            raise InvalidArgumentError(f"tread={tread!r}; expected a finite tread > 0 m")
        if not math.isfinite(rise):
            raise InvalidArgumentError(f"rise={rise!r}; expected a finite rise [m]")
        if last < first:
            raise InvalidArgumentError(f"stairs first={first} > last={last}")
        import meshcat.geometry as mg

        bottom = min(first * rise, last * rise) - STAIR_BASE
        with self._talking():
            self.vis[STAIRS_NODE].delete()
            for k in range(first, last + 1):
                # a block from the bottom up to the tread, capped by a darker tread plate
                for part, z0, z1, color in (
                    ("block", bottom, k * rise - TREAD_PLATE, _STAIR_COLORS[k % 2]),
                    ("plate", k * rise - TREAD_PLATE, k * rise, _TREAD_COLOR),
                ):
                    node = self.vis[STAIRS_NODE][f"tread_{k - first:03d}"][part]
                    node.set_object(
                        mg.Box([tread, STAIR_DEPTH, z1 - z0]), mg.MeshLambertMaterial(color=color)
                    )
                    centre = np.array([k * tread, 0.0, 0.5 * (z0 + z1)])
                    node.set_transform(pin.SE3(np.eye(3), centre).homogeneous)

    def draw_paths(self, q_pin: ArrayLike) -> None:
        """Draw the world path of each foot (the swing-foot arcs) as a line of its leg's colour."""
        import meshcat.geometry as mg

        paths = foot_paths(self.robot, q_pin)
        with self._talking():
            self.vis[PATHS_NODE].delete()
            for leg, p in paths.items():
                pts = (p + np.array([0.0, 0.0, 0.003])).T.astype(np.float32)
                self.vis[PATHS_NODE][leg].set_object(
                    mg.Line(
                        mg.PointsGeometry(pts),
                        mg.LineBasicMaterial(color=self._leg_color(leg), linewidth=2),
                    )
                )

    def _leg_color(self, leg: str) -> int:
        jid = self.robot.model.getJointId(self.robot.legs[leg].hip_joint)
        for g in self.robot.visual_model.geometryObjects:
            if g.parentJoint == jid:
                return _rgb(g.meshColor)
        return _PATH_COLORS[leg]

    def set_camera(self, target: ArrayLike, position: ArrayLike) -> None:
        """Point the camera from world ``position`` at world ``target`` (x, y, z) [m].

        Meshcat 0.3.2's orbit controls always aim at the origin of the page's scene, so the
        target is brought there by shifting the scene root ``/meshcat`` (everything drawn
        through :attr:`vis`) by ``-target``; the mouse then orbits around the target.
        """
        tgt = np.asarray(target, dtype=float)
        off = np.asarray(position, dtype=float) - tgt
        if tgt.shape != (3,) or off.shape != (3,) or not np.all(np.isfinite(np.r_[tgt, off])):
            raise InvalidArgumentError("camera target and position must be finite (x, y, z)")
        with self._talking():
            self.vis.set_transform(pin.SE3(np.eye(3), -tgt).homogeneous)
            # the camera sits in a frame rotated by +90 deg about x (three.js is y-up)
            self.vis["/Cameras/default/rotated/<object>"].set_property(
                "position", [float(off[0]), float(off[2]), float(-off[1])]
            )

    def frame_box(self, lo: ArrayLike, hi: ArrayLike, fov: float = CAMERA_FOV) -> None:
        """Aim the camera from the side (a little ahead and above) so that the x-z rectangle
        ``lo``..``hi`` (world (x, z) corners [m]) fills a 16:9 page; ``fov`` is the vertical
        field of view [deg]."""
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        if lo.shape != (2,) or hi.shape != (2,) or not np.all(np.isfinite(np.r_[lo, hi])):
            raise InvalidArgumentError("frame_box corners must be finite (x, z) pairs")
        if not (math.isfinite(fov) and 1.0 <= fov <= 170.0):
            raise InvalidArgumentError(f"fov={fov!r}; expected degrees in [1, 170]")
        centre, half = 0.5 * (lo + hi), 0.5 * np.abs(hi - lo)
        tan_v = math.tan(math.radians(fov / 2))
        dist = 1.15 * max(half[1] / tan_v, half[0] / (tan_v * 16 / 9)) + STAIR_DEPTH / 2
        direction = np.array([-0.3, -1.0, 0.35])
        direction /= np.linalg.norm(direction)
        target = np.array([centre[0], 0.0, centre[1]])
        with self._talking():
            self.vis["/Cameras/default/rotated/<object>"].set_property("fov", float(fov))
        self.set_camera(target, target + dist * direction)

    def frame_camera(self, q_pin: ArrayLike, fov: float = CAMERA_FOV) -> None:
        """Aim the camera from the side at the whole motion (feet, hips and head)."""
        qp, _ = as_samples(q_pin, "q_pin", self.robot.model.nq)
        paths = foot_paths(self.robot, qp)
        xs = np.concatenate([qp[:, 0]] + [p[:, 0] for p in paths.values()])
        zs = np.concatenate(
            [qp[:, 1] + self.robot.torso_length] + [p[:, 2] for p in paths.values()]
        )
        self.frame_box((xs.min() - 0.3, zs.min() - 0.2), (xs.max() + 0.3, zs.max() + 0.2), fov)

    def set_scene(self, q_pin: ArrayLike, rise: float, tread: float) -> tuple[int, int]:
        """Draw the stairs under the whole motion (one more tread at each end), the foot paths
        and the first posture, and frame the camera on them.

        Returns
        -------
        (first, last) : the tread indices drawn (tread k centred at x = k * tread, z = k * rise)
        """
        qp, _ = as_samples(q_pin, "q_pin", self.robot.model.nq)
        first, last = stair_range(self.robot, qp, tread, margin=1)
        self.draw_stairs(rise, tread, first, last)
        self.draw_paths(qp)
        self.display(qp[0])
        head = float(np.max(qp[:, 1])) + self.robot.torso_length + 0.1
        top = max(head, last * rise, first * rise)
        bottom = min(first * rise, last * rise) - STAIR_BASE
        self.frame_box(((first - 0.5) * tread, bottom), ((last + 0.5) * tread, top))
        return first, last

    # ------------------------------------------------------------------ motion
    def play(
        self,
        times: ArrayLike,
        frames: ArrayLike,
        loop: bool = False,
        realtime: bool = True,
        speed: float = 1.0,
        loops: int | None = None,
    ) -> None:
        """Play a motion live by streaming the postures to the server (this stops and discards a
        recorded animation, which would override them in the page).

        Parameters
        ----------
        times : (M,) array [s]
        frames : (M, nq) array
            Pinocchio configurations (see :func:`chain_steps`, :func:`trajectory_frames`).
        loop : bool
            Start over at the end, until interrupted (KeyboardInterrupt).
        realtime : bool
            Follow the wall clock (skipping frames if drawing is slower); otherwise show every
            frame as fast as possible.
        speed : float
            Playback rate (2.0 plays twice as fast).
        loops : int, optional
            With ``loop``, stop after this many passes.
        """
        qp, _ = as_samples(frames, "frames", self.robot.model.nq)
        ts = _check_times(times, qp.shape[0])
        if not (math.isfinite(speed) and speed > 0):
            raise InvalidArgumentError(f"speed={speed!r}; expected a playback rate > 0")
        passes = 0
        while True:
            start = time.monotonic()
            i = 0
            while i < len(ts):
                if realtime:
                    now = ts[0] + (time.monotonic() - start) * speed
                    j = int(np.searchsorted(ts, now, side="right")) - 1
                    if j < i:  # ahead of the clock: wait for frame i
                        time.sleep(min((ts[i] - now) / speed, 0.1))
                        continue
                    i = j
                self.display(qp[i])
                i += 1
            passes += 1
            if not loop or (loops is not None and passes >= loops):
                return

    def record(
        self,
        times: ArrayLike,
        frames: ArrayLike,
        fps: float = 30.0,
        loop: bool = True,
        play: bool = True,
    ) -> int:
        """Record a motion as a Meshcat animation (played in the page, and kept by
        :meth:`static_html`). Returns the number of keyframes.

        Parameters
        ----------
        times : (M,) array [s]
        frames : (M, nq) array
        fps : float
            Keyframes per second; postures are interpolated linearly in between samples.
        loop : bool
            Repeat forever in the page (else play once and stay at the last posture).
        play : bool
            Start playing as soon as the page loads.
        """
        import meshcat.animation

        qp, _ = as_samples(frames, "frames", self.robot.model.nq)
        ts = _check_times(times, qp.shape[0])
        if not (math.isfinite(fps) and fps > 0):
            raise InvalidArgumentError(f"fps={fps!r}; expected keyframes per second > 0")
        numbers, resampled = _resample(ts, qp, fps)
        anim = meshcat.animation.Animation(default_framerate=fps)
        viz = self._viz
        live = viz.viewer
        try:
            for number, qi in zip(numbers, resampled, strict=True):
                # Pinocchio's visualizer places the bodies through viz.viewer: point it at a frame
                viz.viewer = anim.at_frame(self.vis, float(number))
                viz.display(qi)
        finally:
            viz.viewer = live
        with self._talking():
            self.vis.set_animation(anim, play=play, repetitions=math.inf if loop else 1)
        self._animated = True
        return len(numbers)

    def clear_animation(self) -> None:
        """Stop and discard the recorded animation (the page then follows :meth:`display`)."""
        import meshcat.animation

        with self._talking():
            self.vis.set_animation(meshcat.animation.Animation(), play=False)
        self._animated = False

    def replay(
        self,
        t: ArrayLike,
        q: ArrayLike,
        stance: str = "left",
        rise: float = 0.2,
        tread: float = 0.4,
        steps: int = 5,
        fps: float = 30.0,
        record: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Show one solved step chained ``steps`` times on its stairs (see :func:`chain_steps`),
        recorded as a looping animation unless ``record`` is False. Returns (times, frames)."""
        times, frames = chain_steps(self.robot, t, q, stance, rise, tread, steps)
        self.set_scene(frames, rise, tread)
        if record:
            self.record(times, frames, fps=fps, loop=True)
        return times, frames

    def replay_solution(self, solution, steps: int = 5, fps: float = 30.0, record: bool = True):
        """:meth:`replay` of a :class:`rabbit_pin.Solution` on its own stairs."""
        st = solution.problem.stairs
        return self.replay(
            solution.t, solution.q, solution.problem.stance, st.rise, st.tread, steps, fps, record
        )

    # ------------------------------------------------------------------ export
    def static_html(self, title: str = "rabbit_pin replay") -> str:
        """One self-contained HTML page of the current scene and recorded animation (three.js
        and the scene inlined: it needs no server and no network)."""
        with self._talking():
            html = self.vis.static_html()
        return html.replace("<title>MeshCat</title>", f"<title>{_escape(title)}</title>", 1)

    def write_html(self, path: str | os.PathLike[str], title: str = "rabbit_pin replay") -> Path:
        """Write :meth:`static_html` to ``path``; returns the path."""
        out = Path(path)
        try:
            out.write_text(self.static_html(title), encoding="utf-8")
        except OSError as exc:
            raise InvalidArgumentError(f"cannot write the HTML file {out}: {exc}") from None
        return out


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


# ---------------------------------------------------------------------- command-line helpers
def write_replay_html(
    robot: Biped,
    t: ArrayLike,
    q: ArrayLike,
    stance: str = "left",
    rise: float = 0.2,
    tread: float = 0.4,
    steps: int = 5,
    path: str | os.PathLike[str] = "replay.html",
    fps: float = 30.0,
) -> Path:
    """Write one HTML file that replays the step chained ``steps`` times, looping, offline.

    Starts a private Meshcat server on 127.0.0.1 for the time it takes to build the page and
    stops it before returning. Returns the path written.
    """
    times, frames = chain_steps(robot, t, q, stance, rise, tread, steps)  # check before starting
    with Viewer(robot) as v:
        v.set_scene(frames, rise, tread)
        v.record(times, frames, fps=fps, loop=True)
        return v.write_html(path)


def serve_replay(
    robot: Biped,
    t: ArrayLike,
    q: ArrayLike,
    stance: str = "left",
    rise: float = 0.2,
    tread: float = 0.4,
    steps: int = 5,
    port: int | None = None,
    speed: float = 1.0,
    loops: int | None = None,
    out: IO[str] | None = None,
) -> None:
    """Serve a live replay on 127.0.0.1: print the URL, loop the motion until Ctrl-C (or
    ``loops`` passes), then stop the server.

    A KeyboardInterrupt ends the replay normally (this function returns); the server process is
    terminated in every case.
    """
    out = sys.stdout if out is None else out
    times, frames = chain_steps(robot, t, q, stance, rise, tread, steps)
    with Viewer(robot, port=port) as v:
        v.set_scene(frames, rise, tread)
        print(f"Meshcat replay at {v.url}  (Ctrl-C to stop)", file=out, flush=True)
        try:
            v.play(times, frames, loop=True, realtime=True, speed=speed, loops=loops)
        except KeyboardInterrupt:
            print("stopping the Meshcat server", file=out, flush=True)
