"""A still of a MuJoCo closed-loop run: frames of the robot from MuJoCo's own offscreen
renderer (headless through EGL), side by side in one PNG.

    python tools/mujoco_still.py DIR [--push 0.3] [--png PATH] [--times 0.0,0.2,0.55,1.1,2.7,5.3]

from any folder: DIR and PATH are taken from the current folder, PATH defaults to this
checkout's docs/robust-mujoco.png, and this checkout's rabbit_pin is the one imported.

DIR holds a solution.json (e.g. the robust gait of docs/beyond-the-paper.md); the run climbs 10
stairs from a push of --push on dq1, with the paper's friction 0.69 and 150 N m motors, and a
frame is taken at each of --times [s] (world time), the camera following the hip from the side.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # this checkout's rabbit_pin, from any folder
os.environ.setdefault("MUJOCO_GL", "egl")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import rabbit_pin as rp  # noqa: E402
from rabbit_pin.mujoco import run as mjrun  # noqa: E402
from rabbit_pin.mujoco import steps  # noqa: E402


def frames(robot, sol, push: float, times: list[float], size=(480, 360)):
    sim = mjrun.MujocoSimulator(robot, sol, 10, torque_limit=150.0, mu=0.69)
    m, d = sim.mj.m, sim.mj.d
    m.vis.global_.offwidth, m.vis.global_.offheight = max(size[0], 640), max(size[1], 480)
    m.vis.headlight.ambient[:] = (0.55, 0.55, 0.55)  # the model's own light is dim from the side
    m.vis.headlight.diffuse[:] = (0.6, 0.6, 0.6)
    renderer = mujoco.Renderer(m, size[1], size[0])
    cam = mujoco.MjvCamera()
    cam.azimuth, cam.elevation, cam.distance = 90.0, -8.0, 2.0
    todo, shots = sorted(times), []
    advance = steps.StepMonitor.advance

    def watched(self):
        advance(self)
        now = float(d.time)
        if todo and now >= todo[0]:
            todo.pop(0)
            cam.lookat[:] = (d.qpos[0], 0.0, d.qpos[1] - 0.1)
            renderer.update_scene(d, camera=cam)
            shots.append((now, renderer.render().copy()))

    steps.StepMonitor.advance = watched
    try:
        reports, _, extra = sim.run(np.array([push, 0.0, 0.0, 0.0, 0.0]))
    finally:
        steps.StepMonitor.advance = advance
    return shots, reports, extra


def get_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("--push", type=float, default=0.3)
    ap.add_argument("--png", default=str(ROOT / "docs" / "robust-mujoco.png"))
    ap.add_argument("--times", default="0.0,0.2,0.41,0.9,2.7,5.3")
    return ap


def main(argv=None) -> int:
    ap = get_parser()
    args = ap.parse_args(argv)
    try:
        times = [float(t) for t in args.times.split(",")]
    except ValueError:
        ap.error(f"--times {args.times!r}: expected comma-separated times in s")
    if not Path(args.png).parent.is_dir():
        ap.error(f"--png {args.png}: no folder {Path(args.png).parent} to write it in")
    robot = rp.load_rabbit()
    try:
        sol = rp.Solution.load(args.dir)
    except rp.RabbitPinError as exc:
        ap.error(str(exc))
    shots, reports, extra = frames(robot, sol, args.push, times)
    fig, axes = plt.subplots(1, len(shots), figsize=(2.4 * len(shots), 2.4))
    for ax, (t, img) in zip(np.atleast_1d(axes), shots, strict=True):
        ax.imshow(img)
        ax.set_title(f"t = {t:.2f} s", fontsize=9)
        ax.axis("off")
    verdict = "clean" if extra["clean"] else f"not clean: {reports[-1].ending}"
    fig.suptitle(
        f"MuJoCo {mujoco.__version__}: push {args.push:+g} rad/s on dq1, "
        f"{extra['climbed']} stairs, {verdict}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(args.png, dpi=110)
    print(f"wrote {args.png} ({len(shots)} frames; {verdict})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
