"""The push-margin gait of issue #15 against the nominal exact gait: how it is found, what it
costs and how each survives pushes in both engines.

    PYTHONPATH=. python benchmarks/robust_gait.py [--out DIR] [--json PATH] [--pushes LIST]

1. The nominal exact periodic gait (``climb --exact --hip-back 0.4 --degree 6 --solver
   SLSQP``, written to ``--out`` + ``_nominal``) and the robust one (``ROBUST``: torso lean
   0.10 rad, Bezier degree 8, T = 0.55 s, the plan's friction 0.55 and normal-force floor 30
   N, push margin 0.3 rad/s; written to ``--out``, default ``robust``), solved by the CLI.
2. For both gaits: cost, max |u|, min F_z and max friction (nominal and along the pushed zero
   dynamics), the return map's |eigenvalues|, and the push table (each push on dq1, 10 stairs,
   the paper's friction 0.69 and the motors' 150 N m) in the rigid simulator and in MuJoCo.
Writes the figures to ``--json`` (default ``benchmarks/robust_gait.json``). About 2 minutes.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
from pathlib import Path

import numpy as np

import rabbit_pin as rp
from rabbit_pin.cli import main as cli
from rabbit_pin.formulations import PhaseFormulation
from rabbit_pin.simulate import stability

NOMINAL = ["--exact", "--hip-back", "0.4", "--degree", "6", "--solver", "SLSQP"]
#: the robust gait: another posture and duration, margins in the plan, the push margin
ROBUST = [*NOMINAL[:3], "--torso-lean", "0.10", "--degree", "8", "--duration", "0.55"]
ROBUST += ["--mu", "0.55", "--normal-force", "30", "--push-margin", "0.3", "--solver", "SLSQP"]
#: the ground and the motors the gaits are tested on
MU, TORQUE = 0.69, 150.0


def solve_cli(args: list[str], out: Path) -> rp.Solution:
    with contextlib.redirect_stdout(io.StringIO()):
        code = cli(["climb", *args, "--no-figures", "--quiet", "--output", str(out)])
    if code != 0:
        raise SystemExit(f"climb {' '.join(args)} exited {code}")
    return rp.Solution.load(out)


def phase_decision(sol: rp.Solution) -> np.ndarray:
    """The exact formulation's x of a saved solution: free Bezier coefficients, theta_dot+."""
    c = np.asarray(sol.coefficients)
    return np.concatenate((c[1:, 1:-1].ravel(), [sol.solver["phase"]["theta_dot_plus"]]))


def pushed_margins(robot, sol: rp.Solution, push: float) -> dict:
    """min F_z and max |F_x|/F_z along the zero dynamics pushed by +-push (dense grid)."""
    form = PhaseFormulation(robot, sol.problem.with_(push=push))
    out = {}
    for sign in (1.0, -1.0):
        xp, _ = form.pushed(phase_decision(sol), sign, False)
        s = form.samples(xp, form.dense_grid)
        grf = robot.inverse_dynamics(s.q, s.dq, s.ddq, sol.problem.stance).grf
        out[f"{sign * push:+g}"] = {
            "min_fz": float(grf[:, 1].min()),
            "max_friction": float(np.max(np.abs(grf[:, 0]) / grf[:, 1])),
            "duration": float(s.duration),
        }
    return out


def summary(robot, sol: rp.Solution) -> dict:
    m = sol.metrics
    sim = rp.Simulator(robot, sol, torque_limit=TORQUE, mu=MU)
    reports, _, states = sim.run(10)
    stance = sol.problem.stance if len(states) % 2 == 1 else "right"
    st = stability(sim, states, stance)
    return {
        "cost": sol.cost,
        "max_abs_u": [float(v) for v in np.abs(np.asarray(sol.u)).max(axis=0)],
        "min_fz": m["min_fz"],
        "max_friction": m["max_friction"],
        "plan_mu": sol.problem.limits.mu,
        "plan_normal_force": sol.problem.limits.normal_force,
        "push_margin": sol.problem.push,
        "pushed_zero_dynamics": pushed_margins(robot, sol, 0.3),
        "max_abs_eigenvalue": st["max_abs_eigenvalue"],
        "clean_unpushed": all(r.ok for r in reports) and len(reports) == 10,
    }


def push_table(robot, sol: rp.Solution, pushes) -> list[dict]:
    from rabbit_pin.mujoco import simulate_mujoco

    rows = []
    for push in pushes:
        sim = rp.Simulator(robot, sol, torque_limit=TORQUE, mu=MU)
        reps, _, _ = sim.run(10, np.array([push, 0, 0, 0, 0]))
        rows.append(_row("rigid", push, reps, [r.touchdown_time for r in reps]))
        reps, _, extra = simulate_mujoco(robot, sol, 10, push, torque_limit=TORQUE, mu=MU)
        rows.append(_row("mujoco", push, reps, [r.duration for r in reps]))
        print(f"  {rows[-2]['text']}\n  {rows[-1]['text']}", flush=True)
    return rows


def _row(engine: str, push: float, reps, durations) -> dict:
    clean = len(reps) == 10 and all(r.ok for r in reps)
    last = reps[-1]
    text = (
        f"{engine:6s} push {push:+.2f}: {'clean, 10 stairs' if clean else 'FAILED'}; "
        f"first step {durations[0]:.3f} s, steps {len(reps)}, last ending {last.ending} at "
        f"{last.end_time:.3f} s; max friction {max(r.max_friction for r in reps):.3f}, "
        f"min F_z {min(r.min_fz for r in reps):.1f} N"
    )
    return {
        "engine": engine, "push": push, "clean": clean, "steps": len(reps),
        "ending": last.ending, "end_time": last.end_time, "first_step": durations[0],
        "max_friction": max(r.max_friction for r in reps),
        "min_fz": min(r.min_fz for r in reps), "text": text,
    }  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="robust", help="where to write the robust gait")
    ap.add_argument("--json", default="benchmarks/robust_gait.json")
    ap.add_argument("--pushes", default="-0.3,-0.2,0,0.2,0.3", help="pushes on dq1 [rad/s]")
    args = ap.parse_args(argv)
    robot = rp.load_rabbit()
    pushes = [float(v) for v in args.pushes.split(",")]
    out = Path(args.out)
    nominal = solve_cli(NOMINAL, out.with_name(out.name + "_nominal"))
    print(f"nominal exact gait: J {nominal.cost:.2f}", flush=True)
    robust = solve_cli(ROBUST, out)
    print(f"robust gait: J {robust.cost:.2f} ({robust.message})", flush=True)
    result = {
        "commands": {"nominal": NOMINAL, "robust": ROBUST},
        "solve_s": {"nominal": nominal.wall_time, "robust": robust.wall_time},
    }
    for name, sol in (("nominal", nominal), ("robust", robust)):
        print(f"{name}:", flush=True)
        result[name] = summary(robot, sol)
        result[name]["pushes"] = push_table(robot, sol, pushes)
    for name in ("nominal", "robust"):
        r = result[name]
        print(
            f"{name}: J {r['cost']:.2f}, max |u| {np.round(r['max_abs_u'], 1).tolist()}, min F_z "
            f"{r['min_fz']:.1f} N, max friction {r['max_friction']:.3f}, |eig| "
            f"{r['max_abs_eigenvalue']:.3f}, pushed zero dynamics {r['pushed_zero_dynamics']}"
        )
    Path(args.json).write_text(json.dumps(result, indent=1, default=float))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
