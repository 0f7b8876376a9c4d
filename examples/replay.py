"""Replay a solved gait: one self-contained HTML page that plays offline, or a live viewer.

    python examples/replay.py out --html replay.html        # a solution directory (or file)
    python examples/replay.py --fast --html replay.html     # solve the level walk first
    python examples/replay.py out --live                    # Meshcat in the browser, Ctrl-C ends

``out`` is a folder written by ``rabbit-pin climb/descend/walk --output out`` or by
``examples/paper_climb.py``. The page (``rp.write_replay_html``) holds three.js and the scene,
so it opens from disk with no network; the step is chained ``--steps`` times on its stairs and
loops. ``--live`` starts ``rp.Viewer``, a Meshcat server on 127.0.0.1 only, prints its address
and plays the gait until interrupted. RABBIT only (a solution of another robot needs that
robot: ``rabbit-pin view DIR --robot ...``). ``RABBIT_PIN_FAST=1`` is the same as ``--fast``.
"""

from __future__ import annotations

import argparse
import os
import time

import rabbit_pin as rp


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("solution", nargs="?", help="solution.json or its directory")
    ap.add_argument("--fast", action="store_true", help="no solution given: solve the level walk")
    ap.add_argument("--html", default="replay.html", help="the page to write")
    ap.add_argument("--steps", type=int, default=3, help="stairs to chain (default 3)")
    ap.add_argument("--live", action="store_true", help="serve it live in a Meshcat viewer")
    args = ap.parse_args(argv)
    fast = args.fast or os.environ.get("RABBIT_PIN_FAST") == "1"

    robot = rp.load_rabbit()
    if args.solution:
        sol = rp.Solution.load(args.solution)
    else:
        rise = 0.0 if fast else 0.2
        sol = rp.solve(rp.stair_problem(robot, rise=rise), robot, maxiter=500 if fast else 2000)
        print(sol.message)
    stairs = sol.problem.stairs
    if args.live:
        with rp.Viewer(robot) as viewer:
            print(f"open {viewer.url}  (Ctrl-C to stop)")
            viewer.replay_solution(sol, steps=args.steps)
            try:
                while True:
                    time.sleep(1.0)
            except KeyboardInterrupt:
                pass
        return 0
    path = rp.write_replay_html(
        robot,
        sol.t,
        sol.q,
        stance=sol.problem.stance,
        rise=stairs.rise,
        tread=stairs.tread,
        steps=args.steps,
        path=args.html,
    )
    print(f"wrote {path}: open it in a browser (it plays offline)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
