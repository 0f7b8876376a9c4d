"""Browser replay (``rabbit_pin.viewer``): chaining a step up the stairs, the private Meshcat
server (127.0.0.1 only, gone after close), and the offline HTML page in a real headless Chromium.

The step used here is made up (the optimizer's solution is not needed): Table 2's initial and
final configurations joined by a linear interpolation plus a swing-leg bump that vanishes at both
ends, so the final posture still relabels to the initial one.

Set ``RABBIT_PIN_DOCS_PNG=docs/replay.png`` to also save the browser test's screenshot there.
"""

from __future__ import annotations

import contextlib
import io
import ipaddress
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
import urllib.request
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pinocchio as pin
import pytest

import rabbit_pin as rp
from rabbit_pin.cli import main
from rabbit_pin.errors import InvalidArgumentError, RabbitPinError, ViewerError
from rabbit_pin.model import other_leg
from rabbit_pin.viewer import (
    SERVER_HOST,
    Viewer,
    chain_steps,
    foot_paths,
    stair_range,
    step_stances,
    trajectory_frames,
    write_replay_html,
)
from rabbit_pin.viewer.frames import resample

#: Playwright's waits [ms]: a bound against a hang, not a delay (the pages are ready in a few
#: seconds on an idle machine and took over 30 s on a loaded one).
BROWSER_TIMEOUT = 180_000

Q_INITIAL = np.array([0.2618, 1.3140, -1.2267, -0.0219, 0.0])  # the paper's Table 2
Q_FINAL = np.array([0.1964, 0.0, 0.0219, 1.2267, 1.3140])
#: Added to the swing hip (q4) and knee (q5) with weight sin(pi s): the swing foot lifts.
SWING_BUMP = np.array([0.0, 0.0, 0.0, 0.6, 1.3])
CHROMIUM = Path("/usr/bin/chromium")
REPO = Path(__file__).resolve().parent.parent


def step_trajectory(n: int = 26, duration: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """(t (n,), q (n, 5)) from Table 2's initial to its final configuration."""
    t = np.linspace(0.0, duration, n)
    s = t / duration
    q = Q_INITIAL + np.outer(s, Q_FINAL - Q_INITIAL) + np.outer(np.sin(np.pi * s), SWING_BUMP)
    return t, q


@pytest.fixture(scope="module")
def step() -> tuple[np.ndarray, np.ndarray]:
    return step_trajectory()


def foot_xz(robot, q_pin: np.ndarray, leg: str) -> np.ndarray:
    """World (x, z) of a foot by Pinocchio forward kinematics, (M, 2)."""
    model, data = robot.model, robot.model.createData()
    fid = model.getFrameId(robot.legs[leg].foot_frame)
    out = []
    for qi in np.atleast_2d(q_pin):
        pin.forwardKinematics(model, data, qi)
        out.append(pin.updateFramePlacement(model, data, fid).translation[[0, 2]])
    return np.array(out)


# ---------------------------------------------------------------------- chaining steps
def test_step_trajectory_is_a_periodic_step(robot, step):
    t, q = step
    assert np.allclose(robot.relabel(q[-1], "left"), q[0], atol=1e-4)
    assert np.allclose(robot.points(q[0])["swing_foot"], [-0.4, -0.2], atol=1e-4)
    assert np.allclose(robot.points(q[-1])["swing_foot"], [0.4, 0.2], atol=1e-4)


def test_step_stances_alternate():
    assert step_stances("left", 4) == ["left", "right", "left", "right"]
    assert step_stances("right", 1) == ["right"]
    with pytest.raises(InvalidArgumentError, match="stance"):
        step_stances("middle", 2)


@pytest.mark.parametrize(
    ("stance", "rise", "tread", "steps"),
    [("left", 0.2, 0.4, 5), ("right", -0.15, 0.3, 4), ("left", 0.0, 0.4, 2)],
)
def test_chain_steps_puts_stance_foot_k_at_k_tread_k_rise(robot, step, stance, rise, tread, steps):
    t, q = step
    n = len(t)
    times, frames = chain_steps(robot, t, q, stance, rise, tread, steps)
    assert frames.shape == (steps * (n - 1) + 1, robot.model.nq)
    assert times.shape == (len(frames),)
    assert np.all(np.diff(times) > 0), "the duplicate instant at each junction is dropped"
    assert times[0] == t[0] and times[-1] == pytest.approx(steps * t[-1])
    for k, leg in enumerate(step_stances(stance, steps)):
        idx = np.arange(k * (n - 1) + (k > 0), (k + 1) * (n - 1) + 1)
        feet = foot_xz(robot, frames[idx], leg)  # Pinocchio FK, not the paper kinematics
        assert np.allclose(feet, [k * tread, k * rise], atol=1e-9), f"step {k}"
        # the motion in step k is the same q(t), in the stance frame of that step's leg
        qk, _ = robot.paper_coordinates(frames[idx], None, leg)
        assert np.allclose(qk, q[idx - k * (n - 1)], atol=1e-9)
        assert np.allclose(times[idx], t[idx - k * (n - 1)] + k * t[-1])


def test_chain_steps_posture_is_continuous_at_junctions(robot, step):
    t, q = step
    n, steps, rise, tread = len(t), 5, 0.2, 0.4
    times, frames = chain_steps(robot, t, q, "left", rise, tread, steps)
    within = np.max(np.abs(np.diff(frames[:n], axis=0)))
    for k, leg in enumerate(step_stances("left", steps - 1)):
        end_k = robot.configuration(q[-1], leg, (k * tread, k * rise))
        start_next = robot.configuration(q[0], other_leg(leg), ((k + 1) * tread, (k + 1) * rise))
        assert np.max(np.abs(end_k - start_next)) < 1e-3, f"junction {k} -> {k + 1}"
        j = (k + 1) * (n - 1)
        assert np.allclose(frames[j], end_k)
        # no jump across the junction: the next increment is like the ones inside a step
        assert np.max(np.abs(frames[j + 1] - frames[j])) < 1.5 * within
    # the swing foot of step k lands where the stance foot of step k + 1 stands
    swing = foot_xz(robot, frames[n - 1], "right")[0]
    assert np.allclose(swing, [tread, rise], atol=1e-3)


def test_trajectory_frames_follows_per_sample_stance_and_foot(robot, step):
    t, q = step
    stances = ["left"] * 10 + ["right"] * (len(t) - 10)
    feet = np.column_stack([np.linspace(0.0, 1.0, len(t)), np.linspace(0.0, -0.5, len(t))])
    times, frames = trajectory_frames(robot, t, q, stances, feet)
    assert np.array_equal(times, t)
    assert np.allclose(foot_xz(robot, frames[:10], "left"), feet[:10])
    assert np.allclose(foot_xz(robot, frames[10:], "right"), feet[10:])
    # one stance and one foot for all samples; an impact may repeat an instant
    t2 = t.copy()
    t2[5] = t2[4]
    _, frames2 = trajectory_frames(robot, t2, q, "right", (0.4, 0.2))
    assert np.allclose(foot_xz(robot, frames2, "right"), [0.4, 0.2])


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda r, t, q: trajectory_frames(r, t, q, ["left"] * 3, (0, 0)), "stance_per_sample"),
        (lambda r, t, q: trajectory_frames(r, t, q, "up", (0, 0)), "stance"),
        (lambda r, t, q: trajectory_frames(r, t, q, "left", np.zeros((3, 2))), "foot_per_sample"),
        (lambda r, t, q: trajectory_frames(r, t[::-1], q, "left", (0, 0)), "decreasing"),
        (lambda r, t, q: trajectory_frames(r, t[:-1], q, "left", (0, 0)), "samples"),
        (lambda r, t, q: chain_steps(r, t, q[:, :4]), "shape"),
        (lambda r, t, q: chain_steps(r, t, q, steps=0), "steps"),
        (lambda r, t, q: chain_steps(r, t, q, steps=2.5), "steps"),
        (lambda r, t, q: chain_steps(r, t, q, tread=0.0), "tread"),
        (lambda r, t, q: chain_steps(r, t, q, rise=float("nan")), "rise"),
        (lambda r, t, q: chain_steps(r, np.zeros(len(t)), q), "strictly increasing"),
        (lambda r, t, q: chain_steps(r, t[:1], q[:1]), "two"),
    ],
)
def test_bad_trajectories_raise_invalid_argument(robot, step, call, match):
    t, q = step
    with pytest.raises(InvalidArgumentError, match=match):
        call(robot, t, q)


def test_foot_paths_and_stair_range(robot, step):
    t, q = step
    _, frames = chain_steps(robot, t, q, "left", 0.2, 0.4, 5)
    paths = foot_paths(robot, frames)
    assert set(paths) == {"left", "right"} and paths["left"].shape == (len(frames), 3)
    # feet visit treads -1 (first swing foot) .. 5 (last landing): one more each side is drawn
    assert stair_range(robot, frames, 0.4) == (-2, 6)


def test_resample_hits_the_grid_and_the_last_instant():
    times = np.array([0.0, 0.1, 0.1, 0.25])  # a repeated instant keeps the later sample
    frames = np.array([[0.0], [1.0], [5.0], [6.5]])
    numbers, out = resample(times, frames, fps=10.0)
    assert np.allclose(numbers, [0.0, 1.0, 2.0, 2.5])
    assert np.allclose(out[:, 0], [0.0, 5.0, 6.0, 6.5])


# ---------------------------------------------------------------------- the live server
def _listening_sockets(pid: int) -> set[tuple[str, int]]:
    """(address, port) of the TCP sockets that process ``pid`` listens on."""
    try:
        import psutil
    except ImportError:
        psutil = None
    if psutil is not None:
        proc = psutil.Process(pid)
        conns = (
            proc.net_connections("inet")
            if hasattr(proc, "net_connections")
            else (proc.connections("inet"))
        )
        return {(c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN}
    if not Path("/proc/net/tcp").exists():
        pytest.skip("needs psutil or Linux's /proc to list a process's sockets")
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        with contextlib.suppress(OSError):
            link = os.readlink(fd)
            if link.startswith("socket:["):
                inodes.add(link[8:-1])
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with contextlib.suppress(OSError), open(table) as f:
            for line in f.readlines()[1:]:
                cols = line.split()
                if cols[3] != "0A" or cols[9] not in inodes:  # 0A = LISTEN
                    continue
                addr, port = cols[1].split(":")
                raw = bytes.fromhex(addr)
                raw = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
                found.add((str(ipaddress.ip_address(raw)), int(port, 16)))
    return found


def _process_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    status = Path(f"/proc/{pid}/status")
    with contextlib.suppress(OSError):  # a zombie has exited too, but was not reaped
        return "State:\tZ" in status.read_text()
    return False


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            with contextlib.suppress(OSError):
                stat = (d / "stat").read_text()
                if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
    return out


def test_live_server_listens_on_localhost_only_and_is_gone_after_close(robot):
    with Viewer(robot) as v:
        pid = v.pid
        web, zmq_url = urlparse(v.url), urlparse(v.zmq_url)
        assert web.hostname == SERVER_HOST and zmq_url.hostname == SERVER_HOST
        sockets = _listening_sockets(pid)
        assert {(SERVER_HOST, web.port), (SERVER_HOST, zmq_url.port)} <= sockets
        assert {ip for ip, _ in sockets} == {"127.0.0.1"}, sockets
        with urllib.request.urlopen(v.url, timeout=10) as page:  # the page is served locally
            assert page.status == 200 and b"MeshCat.Viewer" in page.read()
    assert v.closed and _process_gone(pid)
    with pytest.raises(OSError):
        socket.create_connection((SERVER_HOST, web.port), timeout=2).close()
    with pytest.raises(ViewerError, match="closed"):
        v.display(Q_INITIAL, "left")
    v.close()  # twice is fine


def test_serve_replay_stops_its_server_on_ctrl_c(tmp_path, step):
    """Ctrl-C while the replay plays ends it normally and stops the server. The interrupt is
    sent once the replay has announced that it plays (an event, not a delay: a SIGINT that
    came before the replay's ``try`` would be an uncaught KeyboardInterrupt), and the waits
    are bounds against a hang only."""
    t, q = step
    np.savez(tmp_path / "step.npz", t=t, q=q)
    code = textwrap.dedent(
        f"""
        import numpy as np
        from rabbit_pin import load_rabbit
        from rabbit_pin.viewer import Viewer, serve_replay
        play = Viewer.play
        def announced(self, *args, **kwargs):
            print("playing", flush=True)
            return play(self, *args, **kwargs)
        Viewer.play = announced
        d = np.load({str(tmp_path / "step.npz")!r})
        serve_replay(load_rabbit(), d["t"], d["q"], "left", 0.2, 0.4, 3)
        print("returned", flush=True)
        """
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    try:
        line = proc.stdout.readline()
        assert "http://127.0.0.1:" in line, line + proc.stderr.read()
        servers = _children(proc.pid)
        assert len(servers) == 1
        assert {ip for ip, _ in _listening_sockets(servers[0])} == {"127.0.0.1"}
        line = proc.stdout.readline()
        assert line.strip() == "playing", line + proc.stderr.read()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "returned" in out
    assert _process_gone(servers[0])


def test_viewer_port_in_use_is_a_clear_error(robot):
    with socket.socket() as busy:
        busy.bind((SERVER_HOST, 0))
        busy.listen()
        port = busy.getsockname()[1]
        with pytest.raises(ViewerError, match=f"Meshcat server on 127.0.0.1:{port}") as info:
            Viewer(robot, port=port)
    assert isinstance(info.value, RabbitPinError)
    assert "in use" in str(info.value)


def test_viewer_rejects_bad_ports_before_starting(robot):
    with pytest.raises(InvalidArgumentError, match="port"):
        Viewer(robot, port=70000)


@pytest.fixture(scope="module")
def viewer(robot):
    with Viewer(robot) as v:
        yield v


def test_viewer_displays_plays_and_records(viewer, robot, step):
    t, q = step
    viewer.display(Q_INITIAL, "right", (0.4, 0.2))
    viewer.display(robot.configuration(Q_FINAL, "left"))
    with pytest.raises(InvalidArgumentError, match="shape"):
        viewer.display(np.zeros(3))
    times, frames = viewer.replay(t, q, "left", 0.2, 0.4, 2, record=False)
    start = time.monotonic()
    viewer.play(times, frames, realtime=True, speed=10.0)
    assert time.monotonic() - start == pytest.approx(0.1, abs=0.25)
    viewer.play(times[:5], frames[:5], realtime=False)
    viewer.play(times, frames, loop=True, realtime=False, loops=2)
    assert viewer.record(times, frames, fps=30) == 31
    html = viewer.static_html()
    assert html.lstrip().startswith("<!DOCTYPE html>")
    assert "<title>rabbit_pin replay</title>" in html
    with pytest.raises(InvalidArgumentError, match="fps"):
        viewer.record(times, frames, fps=0)
    viewer.display(frames[3])  # a live posture discards the recording, which would override it
    assert not viewer.animated


# ---------------------------------------------------------------------- offline page in Chromium
@pytest.fixture(scope="module")
def replay_html(robot, tmp_path_factory):
    t, q = step_trajectory()
    path = tmp_path_factory.mktemp("replay") / "replay.html"
    assert write_replay_html(robot, t, q, "left", 0.2, 0.4, 5, path) == path
    return path


def test_replay_html_is_self_contained(replay_html):
    html = replay_html.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in html
    assert 'src="http' not in html and "src='http" not in html and "<link" not in html


def _robot_pixels(img: np.ndarray) -> int:
    """Pixels of the left leg's orange (R high, G and B much lower): the robot is drawn."""
    r, g, b = (img[..., i].astype(float) for i in range(3))
    return int(np.sum((r > 110) & (r > 1.6 * g) & (r > 2.5 * b)))


def test_replay_html_plays_offline_in_headless_chromium(replay_html):
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (/usr/bin/chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("the playwright Python package is not installed")
    from PIL import Image

    errors: list[str] = []
    off_disk: list[str] = []

    def route(r) -> None:
        if r.request.url.startswith(("file:", "data:")):
            r.continue_()
        else:
            off_disk.append(r.request.url)
            r.abort()

    args = [
        "--no-sandbox",
        "--use-gl=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--no-first-run",
        "--host-resolver-rules=MAP * ~NOTFOUND",
    ]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=args)
        try:
            page = browser.new_page(viewport={"width": 960, "height": 540})
            page.set_default_timeout(BROWSER_TIMEOUT)
            page.on("console", lambda m: m.type == "error" and errors.append(f"console: {m.text}"))
            page.on("pageerror", lambda e: errors.append(f"pageerror: {e}"))
            page.route("**/*", route)
            page.goto(replay_html.as_uri())
            page.wait_for_function(
                "typeof viewer !== 'undefined' && viewer.animator.duration > 0",
                timeout=BROWSER_TIMEOUT,
            )
            assert page.evaluate("viewer.animator.duration") == pytest.approx(2.5)
            assert page.evaluate("viewer.animator.playing")
            # the canvas fills the page (the page's only other element is the controls' bar)
            page.wait_for_timeout(300)
            shots = [np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB"))]
            page.wait_for_timeout(1200)
            shots.append(np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")))
            docs_png = os.environ.get("RABBIT_PIN_DOCS_PNG")
            if docs_png:  # a still of the climb for the README, mid-flight
                page.set_viewport_size({"width": 1280, "height": 720})
                page.evaluate("viewer.animator.pause(); viewer.animator.seek(1.62)")
                page.wait_for_timeout(500)
                page.screenshot(path=docs_png)
        finally:
            browser.close()
    for img in shots:
        assert img.shape[0] > 100 and img.shape[1] > 100
        assert img.std() > 10.0, "blank canvas"
        assert _robot_pixels(img) > 150, "no robot on the canvas"
    moved = np.any(np.abs(shots[0].astype(int) - shots[1].astype(int)) > 30, axis=2)
    assert moved.sum() > 300, "the two frames are the same: the robot does not move"
    assert errors == []
    assert off_disk == [], "the page asked for something that is not in the file"


@pytest.mark.slow
@pytest.mark.xdist_group("default_climb")
def test_view_html_of_the_climb(default_climb, tmp_path):
    _, _, out = default_climb
    html = tmp_path / "climb.html"
    assert main(["view", str(out), "--html", str(html), "--steps", "2"]) == 0
    assert html.stat().st_size > 100_000


@pytest.mark.slow
@pytest.mark.xdist_group("default_climb")
def test_viewer_plays_a_solution(default_climb):
    from rabbit_pin.viewer import Viewer

    _, sol, _ = default_climb
    with Viewer(rp.load_rabbit()) as viewer:
        times, frames = viewer.replay_solution(sol, steps=2)
        assert viewer.url.startswith("http://127.0.0.1:")
    assert frames.shape == (2 * (len(sol.t) - 1) + 1, 7)
    assert times[-1] == pytest.approx(2 * sol.problem.duration)


def test_view_replays_a_simulation_offline(paper, tmp_path):
    paper.save(tmp_path)
    assert main(["simulate", str(tmp_path), "--stairs", "2", "--no-poincare"]) in (0, 2)
    html = tmp_path / "sim.html"
    assert main(["view", str(tmp_path), "--simulation", "--html", str(html)]) == 0
    text = html.read_text()
    assert text.lstrip().startswith("<!DOCTYPE html>") and len(text) > 100_000
