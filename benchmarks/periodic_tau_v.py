"""Periodic step with Table 2's postures: the smallest |tau_v| bound reached, per degree.

    PYTHONPATH=. python benchmarks/periodic_tau_v.py --degrees 4 6 8 --solver SLSQP \
        --json benchmarks/periodic_tau_v.json

For each degree, a continuation in the zero-dynamics bound Limits(tau_v=...) of the periodic
problem ClimbProblem(periodic=True, degree=d) (Table 2's boundary postures, T = 0.5 s, every
other limit at its default):

1. a feasible start at a large bound: a cold solve at ``--start`` N m (doubled up to
   ``--grow`` times if it fails) and/or, from the second degree on, the best solution of a lower
   degree raised to this degree by Bernstein degree elevation (the same motion, so it is
   feasible at that degree's bound) and re-solved there, the bound divided by the factor up to
   ``--grow`` times if that solve fails (``--starts cold|elevate|both``);
2. the bound is multiplied by ``--factor`` (the next bound is factor * min(bound, dense-grid
   max |tau_v|)), each solve warm-started from the last success;
3. on the first failure, ``--bisect`` bisections between the last success and the failure,
   then the chain stops (also at ``--min-bound`` or after ``--budget`` seconds per chain).

A step is a success when ``Solution.success`` holds: converged, and every limit (tau_v
included) met on the dense grid. The JSON (rewritten after every solve) holds the machine and,
under runs[label] (--label, default the solver), every step and the best result per degree; a
run with another label and the same --json adds its own entry.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import platform
import sys
import time

import numpy as np
import pinocchio as pin
import scipy

import rabbit_pin as rp
from rabbit_pin.trajectory import Polynomial


def elevate(c: np.ndarray) -> np.ndarray:
    """Bernstein coefficients (k, n+1) -> (k, n+2) of the same polynomial."""
    n = c.shape[1] - 1
    out = np.empty((c.shape[0], n + 2))
    out[:, 0], out[:, n + 1] = c[:, 0], c[:, n]
    for i in range(1, n + 1):
        a = i / (n + 1)
        out[:, i] = a * c[:, i - 1] + (1.0 - a) * c[:, i]
    return out


def elevate_to(c: np.ndarray, degree: int, duration: float) -> np.ndarray:
    out = c
    while out.shape[1] - 1 < degree:
        out = elevate(out)
    t = np.linspace(0.0, duration, 57)
    before, after = Polynomial(c, duration).evaluate(t), Polynomial(out, duration).evaluate(t)
    for a, b in zip(before, after, strict=True):
        scale = max(1.0, float(np.abs(a).max()))  # the basis loses digits at high degrees
        assert np.allclose(a, b, rtol=0.0, atol=1e-6 * scale), "degree elevation changed q(t)"
    return out


def machine() -> dict:
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pinocchio": pin.__version__,
        "rabbit_pin": rp.__version__,
        "rabbit_pin_path": os.path.dirname(rp.__file__),
        "rabbit_pin_commit": os.environ.get("RABBIT_PIN_COMMIT", ""),
    }


class Study:
    def __init__(self, args) -> None:
        self.args, self.robot = args, rp.load_rabbit()
        self.out = {"args": vars(args), "chains": [], "best": {}}
        self.t0 = time.perf_counter()

    def save(self) -> None:
        self.out["total_wall_s"] = round(time.perf_counter() - self.t0, 1)
        if not self.args.json:
            return
        # One file for both solvers: runs[solver] is this run's, the others' are kept (a lock,
        # so two runs, one per solver, can share the file).
        with open(self.args.json, "a+") as f:
            fcntl.flock(f, fcntl.LOCK_EX)
            f.seek(0)
            text = f.read()
            doc = json.loads(text) if text.strip() else {}
            doc["machine"] = machine()
            doc.setdefault("runs", {})[self.args.label or self.args.solver] = self.out
            f.seek(0)
            f.truncate()
            json.dump(doc, f, indent=1)

    def step(self, chain: dict, degree: int, bound: float, initial, kind: str):
        a = self.args
        problem = rp.ClimbProblem(periodic=True, degree=degree, limits=rp.Limits(tau_v=bound))
        sol = rp.solve(problem, self.robot, solver=a.solver, initial=initial, maxiter=a.maxiter)
        m = sol.metrics
        row = {
            "degree": degree,
            "kind": kind,
            "bound": bound,
            "success": bool(sol.success),
            "cost": sol.cost,
            "max_abs_tau_v": m["max_abs_tau_v"],
            "max_abs_u": m["max_abs_u_all"],
            "max_abs_u_joints": m["max_abs_u"],
            "max_violation": m["max_violation"],
            "iterations": int(sol.iterations),
            "wall_s": round(sol.wall_time, 2),
            "message": sol.message,
        }
        chain["steps"].append(row)
        print(
            f"  deg {degree:2d} {kind:9s} bound {bound:9.4f}  {'ok  ' if sol.success else 'FAIL'}"
            f"  J {sol.cost:10.1f}  |tau_v| {m['max_abs_tau_v']:8.4f}"
            f"  |u| {m['max_abs_u_all']:6.1f}"
            f"  viol {m['max_violation']:.1e}  it {sol.iterations:5d}  {sol.wall_time:6.1f} s"
            + ("" if sol.success else f"  [{sol.message[:70]}]"),
            flush=True,
        )
        self.save()
        return sol, row

    def chain(self, degree: int, start: str, lower: dict | None) -> dict:
        a = self.args
        chain = {"degree": degree, "solver": a.solver, "start": start, "steps": []}
        self.out["chains"].append(chain)
        t0 = time.perf_counter()
        ok = ok_row = None
        if start == "cold":
            bound = a.start
            for _ in range(a.grow + 1):
                sol, row = self.step(chain, degree, bound, None, "start")
                if sol.success:
                    ok, ok_row = sol, row
                    break
                bound *= 2.0
        else:
            c = elevate_to(np.asarray(lower["coefficients"]), degree, 0.5)
            bound = lower["bound"]
            for _ in range(a.grow + 1):  # feasible as it is, but the solve may still fail
                sol, row = self.step(chain, degree, bound, c, "elevated")
                if sol.success:
                    ok, ok_row = sol, row
                    break
                bound /= a.factor
        if ok is None:
            chain["best"] = None
            return chain
        bad = None
        bisections = 0
        while time.perf_counter() - t0 < a.budget:
            b_ok = min(ok_row["bound"], ok_row["max_abs_tau_v"])
            if bad is None:
                bound = a.factor * b_ok
                if bound < a.min_bound:
                    break
                kind = "tighten"
            else:
                if bisections >= a.bisect:
                    break
                bound, kind = 0.5 * (b_ok + bad), "bisect"
                bisections += 1
            sol, row = self.step(chain, degree, bound, ok.coefficients, kind)
            if sol.success:
                ok, ok_row = sol, row
            else:
                bad = bound  # a bisection point lies between the success and the failure
        chain["wall_s"] = round(time.perf_counter() - t0, 1)
        chain["best"] = dict(ok_row, coefficients=ok.coefficients.tolist())
        return chain

    def run(self) -> None:
        a, lower = self.args, None
        for degree in a.degrees:
            starts = ["cold", "elevate"] if a.starts == "both" else [a.starts]
            if lower is None:
                starts = ["cold"]
            results = []
            for s in starts:
                print(f"degree {degree}, {a.solver}, start: {s}", flush=True)
                c = self.chain(degree, s, lower)
                if c["best"] is not None:
                    results.append(c["best"] | {"start": s})
            if results:
                best = min(results, key=lambda r: r["max_abs_tau_v"])  # on the dense grid
                self.out["best"][str(degree)] = {
                    k: v for k, v in best.items() if k != "coefficients"
                }
                lower = best
            self.save()
        self.table()

    def table(self) -> None:
        print(f"\nsmallest bound with success per degree ({self.args.solver}):")
        print("degree  start    bound [N m]  dense |tau_v|  cost J      max |u|  steps  wall [s]")
        for d, b in self.out["best"].items():
            chains = [c for c in self.out["chains"] if c["degree"] == int(d)]
            n = sum(len(c["steps"]) for c in chains)
            w = sum(s["wall_s"] for c in chains for s in c["steps"])
            print(
                f"{d:>6}  {b['start']:7s}  {b['bound']:11.4f}  {b['max_abs_tau_v']:13.4f}"
                f"  {b['cost']:10.1f}  {b['max_abs_u']:7.1f}  {n:5d}  {w:8.1f}"
            )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--degrees", type=int, nargs="+", default=[4, 6, 8])
    ap.add_argument("--start", type=float, default=30.0, help="first bound [N m] (default 30)")
    ap.add_argument("--factor", type=float, default=0.7, help="tightening factor (default 0.7)")
    ap.add_argument("--solver", default="SLSQP", choices=["SLSQP", "trust-constr"])
    ap.add_argument("--json", default=None, help="write the results here")
    ap.add_argument("--label", default=None, help="this run's key in the JSON (default: solver)")
    ap.add_argument("--maxiter", type=int, default=3000, help="iterations per round")
    ap.add_argument("--bisect", type=int, default=3, help="bisections after the first failure")
    ap.add_argument("--grow", type=int, default=2, help="retries of a failed start (x2 / factor)")
    ap.add_argument("--min-bound", type=float, default=1e-3, help="stop below this [N m]")
    ap.add_argument("--budget", type=float, default=1800.0, help="seconds per chain")
    ap.add_argument("--starts", default="both", choices=["cold", "elevate", "both"])
    args = ap.parse_args(argv)
    if not 0.0 < args.factor < 1.0:
        ap.error("--factor must be in (0, 1)")
    Study(args).run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
