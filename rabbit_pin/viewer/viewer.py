"""Browser replay of biped motions with Meshcat: a live viewer and a self-contained HTML file.

A motion is replayed as Pinocchio configurations ``q_pin`` (``x, z, pitch, joint angles``, see
:mod:`rabbit_pin.model.build`) over time (:mod:`rabbit_pin.viewer.frames` makes them).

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
import time
import weakref
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..arguments import instance, is_real
from ..errors import InvalidArgumentError, ViewerError
from ..model import Biped, load_rabbit
from ..model.coordinates import as_samples
from .frames import DEFAULT_STEPS, chain_steps, check_times, foot_paths, resample, stair_range
from .scene import CAMERA_FOV, STAIR_BASE, camera_for_box, stair_boxes
from .server import launch_server, stop_process, tail, wait_server

#: Meshcat path of the robot, the stairs and the foot paths.
ROBOT_NODE = "rabbit"
STAIRS_NODE = "stairs"
PATHS_NODE = "foot_paths"
_PATH_COLORS = {"left": 0xD9541A, "right": 0x1A73CC}


def rgb(color: ArrayLike) -> int:
    c = np.clip(np.asarray(color, dtype=float)[:3], 0.0, 1.0)
    return int(c[0] * 255) << 16 | int(c[1] * 255) << 8 | int(c[2] * 255)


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
        if not (is_real(timeout) and math.isfinite(timeout) and timeout > 0):
            raise InvalidArgumentError(f"timeout={timeout!r}; expected seconds > 0")
        self.robot = load_rabbit() if robot is None else instance("robot", robot, Biped, "a Biped")
        self._closed = False
        self._animated = False
        self._proc, self._err = launch_server(port, zmq_port)
        self.pid = self._proc.pid
        self._finalizer = weakref.finalize(self, stop_process, self._proc, self._err)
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
        self.zmq_url, self.url = wait_server(self._proc, self._err, port, timeout)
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
    def animated(self) -> bool:
        """A recorded animation is playing in the page (it overrides :meth:`display`)."""
        return self._animated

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
                f"{tail(self._err)}"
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

    def draw_stairs(self, rise, tread, first: int, last: int, foot_offset=0.0) -> None:
        """Draw treads k = first..last as boxes (:func:`~rabbit_pin.viewer.scene.stair_boxes`)."""
        import meshcat.geometry as mg

        boxes = stair_boxes(rise, tread, first, last, foot_offset)
        with self._talking():
            self.vis[STAIRS_NODE].delete()
            for name, box, color, centre in boxes:
                node = self.vis[STAIRS_NODE][name]
                node.set_object(box, mg.MeshLambertMaterial(color=color))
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
                return rgb(g.meshColor)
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
        target, position = camera_for_box(lo, hi, fov)
        with self._talking():
            self.vis["/Cameras/default/rotated/<object>"].set_property("fov", float(fov))
        self.set_camera(target, position)

    def set_scene(
        self, q_pin: ArrayLike, rise: float, tread: float, foot_offset: float = 0.0
    ) -> tuple[int, int]:
        """Draw the stairs under the whole motion (one more tread at each end), the foot paths
        and the first posture, and frame the camera on them. Returns (first, last), the tread
        indices drawn (tread k's middle at k * (tread, rise), less ``foot_offset`` in x)."""
        qp, _ = as_samples(q_pin, "q_pin", self.robot.model.nq)
        first, last = stair_range(self.robot, qp, tread, margin=1)
        self.draw_stairs(rise, tread, first, last, foot_offset)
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
        ts = check_times(times, qp.shape[0])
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
        ts = check_times(times, qp.shape[0])
        if not (math.isfinite(fps) and fps > 0):
            raise InvalidArgumentError(f"fps={fps!r}; expected keyframes per second > 0")
        numbers, resampled = resample(ts, qp, fps)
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
        steps: int = DEFAULT_STEPS,
        fps: float = 30.0,
        record: bool = True,
        foot_offset: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Show one solved step chained ``steps`` times on its stairs (see :func:`chain_steps`),
        recorded as a looping animation unless ``record`` is False. Returns (times, frames)."""
        times, frames = chain_steps(self.robot, t, q, stance, rise, tread, steps)
        self.set_scene(frames, rise, tread, foot_offset)
        if record:
            self.record(times, frames, fps=fps, loop=True)
        return times, frames

    def replay_solution(
        self, solution, steps: int = DEFAULT_STEPS, fps: float = 30.0, record: bool = True
    ):
        """:meth:`replay` of a :class:`rabbit_pin.Solution` on its own stairs."""
        st, s = solution.problem.stairs, solution
        args = (s.t, s.q, s.problem.stance, st.rise, st.tread, steps, fps, record, st.foot_offset)
        return self.replay(*args)

    # ------------------------------------------------------------------ export
    def static_html(self, title: str = "rabbit_pin replay") -> str:
        """One self-contained HTML page of the current scene and recorded animation (three.js
        and the scene inlined: it needs no server and no network)."""
        with self._talking():
            html = self.vis.static_html()
        return html.replace("<title>MeshCat</title>", f"<title>{_escape(title)}</title>", 1)

    def write_html(self, path: str | os.PathLike[str], title: str = "rabbit_pin replay") -> Path:
        """Write :meth:`static_html` to ``path`` (atomically); returns the path."""
        from ..solution import write_atomically

        out = Path(path)
        try:
            write_atomically(out, self.static_html(title))
        except OSError as exc:
            raise InvalidArgumentError(f"cannot write the HTML file {out}: {exc}") from None
        return out


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
