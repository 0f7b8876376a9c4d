"""Time the dynamics evaluations and the solve on RABBIT.

    python benchmarks/run.py [--quick] [--json PATH]

Sections (each figure the median of repeated runs, with min-max spread):

1. raw Pinocchio calls (rnea, crba, aba, computeRNEADerivatives, a frame Jacobian);
2. the project's contact inverse dynamics per sample and over N = 1, 10, 100, 1000 samples, with
   and without derivatives, as a ratio to a bare ``pin.rnea`` call timed in the same run;
3. one full evaluation of the default climb's cost, constraints and their Jacobians;
4. the whole default climb: analytic versus finite-difference derivatives, trust-constr versus
   SLSQP (wall time, iterations, evaluations, final cost, success);
5. an independent baseline: the same inverse dynamics through the sympy model the tests use.

``--quick`` (under a minute) uses fewer repetitions and solves only the analytic trust-constr
climb, once; the full run solves each of the four variants three times (about 6 minutes).
The JSON holds the machine, Python, numpy, scipy and pin versions.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import timeit
from pathlib import Path

import numpy as np
import pinocchio as pin
import scipy

import rabbit_pin as rp
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.guess import initial_guess
from rabbit_pin.problem import ClimbProblem
from rabbit_pin.solve import solve

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from reference_model import ReferenceBiped  # noqa: E402  (the tests' independent model)


def measure(fn, repeat: int, number: int) -> dict:
    times = np.array(timeit.repeat(fn, repeat=repeat, number=number)) / number
    return {
        "median_s": float(np.median(times)),
        "min_s": float(times.min()),
        "max_s": float(times.max()),
        "repeat": repeat,
        "number": number,
    }


def _fmt(seconds: float) -> str:
    if seconds >= 1.0:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds * 1e6:.2f} us"


def dynamics_rows(robot, repeat: int, scale: float) -> dict:
    """Sections 1 and 2: raw Pinocchio calls and the contact inverse dynamics."""
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.5, 0.5, (1000, 5))
    dq, ddq = rng.normal(size=(2, 1000, 5))
    x = robot.configuration(q[0])
    v, a = robot.velocity(q[0], dq[0]), robot.acceleration(q[0], dq[0], ddq[0])
    fid = model.getFrameId(robot.legs["right"].foot_frame)
    pin.computeJointJacobians(model, data, x)
    rows = {}

    def n(k: int) -> int:
        return max(1, int(k * scale))

    rows["pin.rnea"] = measure(lambda: pin.rnea(model, data, x, v, a), repeat, n(20000))
    rows["pin.crba"] = measure(lambda: pin.crba(model, data, x), repeat, n(20000))
    rows["pin.aba"] = measure(lambda: pin.aba(model, data, x, v, a), repeat, n(20000))
    rows["pin.computeRNEADerivatives"] = measure(
        lambda: pin.computeRNEADerivatives(model, data, x, v, a), repeat, n(10000)
    )
    rows["pin.computeFrameJacobian"] = measure(
        lambda: pin.computeFrameJacobian(model, data, x, fid), repeat, n(20000)
    )
    for N in (1, 10, 100, 1000):
        for deriv in (False, True):
            name = f"inverse_dynamics N={N}" + (" +derivatives" if deriv else "")
            qs, dqs, ddqs = (q[0], dq[0], ddq[0]) if N == 1 else (q[:N], dq[:N], ddq[:N])
            rows[name] = measure(
                lambda qs=qs, dqs=dqs, ddqs=ddqs, deriv=deriv: robot.inverse_dynamics(
                    qs, dqs, ddqs, derivatives=deriv
                ),
                repeat,
                n(max(2, 4000 // N)),
            )
            rows[name]["samples"] = N
    return rows


def reference_rows(robot, repeat: int, scale: float) -> dict:
    """Section 5: the tests' sympy model (lambdified), beside the Pinocchio path."""
    start = time.perf_counter()
    ref = ReferenceBiped()
    build = time.perf_counter() - start
    rng = np.random.default_rng(1)
    q = rng.uniform(-0.5, 0.5, (100, 5))
    dq, ddq = rng.normal(size=(2, 100, 5))
    err = 0.0
    for i in range(10):  # same answers, or the timing compares different things
        tau_ref, grf_ref = ref.inverse_dynamics(q[i], dq[i], ddq[i])
        out = robot.inverse_dynamics(q[i], dq[i], ddq[i])
        err = max(err, np.abs(out.u - tau_ref[1:]).max(), np.abs(out.grf - grf_ref).max())
    rows = {
        "sympy reference N=1": measure(
            lambda: ref.inverse_dynamics(q[0], dq[0], ddq[0]), repeat, max(1, int(500 * scale))
        ),
        "sympy reference N=100": measure(
            lambda: ref.inverse_dynamics_batch(q, dq, ddq), repeat, max(1, int(10 * scale))
        ),
    }
    rows["sympy reference N=1"]["samples"] = 1
    rows["sympy reference N=100"]["samples"] = 100
    return {"rows": rows, "build_s": build, "max_abs_difference": float(err)}


def evaluation_rows(robot, repeat: int, scale: float) -> dict:
    """Section 3: one evaluation of everything the optimizer asks for, default climb."""
    tr = TimePolynomial(robot, ClimbProblem())
    z = initial_guess(tr)
    num = max(1, int(50 * scale))
    rows = {}

    def uncached(fn):
        def call():
            tr.clear_cache()  # time the real work, not the cache
            return fn()

        return call

    parts = {
        "cost": lambda: tr.cost(z),
        "cost + gradient": uncached(lambda: tr.cost(z, gradient=True)),
        "cost Gauss-Newton Hessian": uncached(lambda: tr.cost_gauss_newton(z)),
        "path rows + Jacobian": lambda: tr.path_rows(z),
        "linear rows (speed, ranges; once per round)": lambda: tr.linear_path_rows(),
    }
    for name, fn in parts.items():
        rows[name] = measure(fn, repeat, num)

    def full():
        tr.clear_cache()
        tr.cost(z, gradient=True)
        tr.cost_gauss_newton(z)  # shares the gradient's derivative evaluation
        tr.path_rows(z)

    rows["one iteration's evaluation (J, grad, GN, rows)"] = measure(full, repeat, num)
    n_rows = len(tr.path_rows(z, jac=False).values)
    n_lin = len(tr.linear_path_rows()[1])
    return {"rows": rows, "samples": len(tr.grid), "path_rows": n_rows, "linear_rows": n_lin}


def solve_rows(robot, quick: bool) -> list[dict]:
    """Section 4: whole default climbs."""
    configs = [("trust-constr", "analytic", 1 if quick else 3)]
    if not quick:
        configs += [("trust-constr", "fd", 3), ("SLSQP", "analytic", 3), ("SLSQP", "fd", 3)]
    out = []
    for solver, deriv, repeats in configs:
        walls, sol = [], None
        for _ in range(repeats):
            start = time.perf_counter()
            sol = solve(ClimbProblem(), robot, solver=solver, derivatives=deriv)
            walls.append(time.perf_counter() - start)
        out.append(
            {
                "solver": solver,
                "derivatives": deriv,
                "repeat": repeats,
                "wall_median_s": float(np.median(walls)),
                "wall_min_s": float(min(walls)),
                "wall_max_s": float(max(walls)),
                "initial_guess_s": float(sol.solver.get("initial_guess_time", 0.0)),
                "success": bool(sol.success),
                "message": sol.message,
                "iterations": int(sol.iterations),
                "rounds": len(sol.solver.get("rounds", [])),
                "evaluations": sol.evaluations,
                "cost": float(sol.cost),
                "max_violation": float(sol.metrics["max_violation"]),
            }
        )
        r = out[-1]
        print(
            f"  solved {solver}/{deriv}: {r['wall_median_s']:.1f} s, success={r['success']}",
            file=sys.stderr,
            flush=True,
        )
    return out


def print_table(title: str, rows: dict, base: float) -> None:
    print(f"\n{title}")
    print(f"{'call':<44} {'median':>11} {'per sample':>11} {'x rnea':>8} {'spread':>24}")
    for name, r in rows.items():
        per = r["median_s"] / r.get("samples", 1)
        r["per_sample_s"] = per
        r["ratio_to_rnea"] = per / base
        spread = f"{_fmt(r['min_s'])} - {_fmt(r['max_s'])}"
        print(
            f"{name:<44} {_fmt(r['median_s']):>11} {_fmt(per):>11} {per / base:8.2f} {spread:>24}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, one solve (< 1 min)")
    ap.add_argument("--json", default="benchmarks/results.json", help="where to write JSON")
    args = ap.parse_args(argv)
    repeat, scale = (5, 0.2) if args.quick else (15, 1.0)
    robot = rp.load_rabbit()
    dyn = dynamics_rows(robot, repeat, scale)
    base = dyn["pin.rnea"]["median_s"]
    print_table("1-2. Pinocchio calls and contact inverse dynamics", dyn, base)
    ev = evaluation_rows(robot, repeat, scale)
    print_table(
        f"3. One evaluation of the default climb ({ev['samples']} samples, {ev['path_rows']} "
        f"path rows, {ev['linear_rows']} linear rows; 16 quadrature nodes)",
        ev["rows"],
        base,
    )
    ref = reference_rows(robot, repeat, scale)
    both = {
        "pinocchio N=1": dyn["inverse_dynamics N=1"],
        "pinocchio N=100": dyn["inverse_dynamics N=100"],
        **ref["rows"],
    }
    print_table(
        f"5. Independent baseline: sympy model (lambdified; built in {ref['build_s']:.1f} s, "
        f"max |difference| {ref['max_abs_difference']:.1e})",
        both,
        base,
    )
    solves = solve_rows(robot, args.quick)
    print("\n4. The whole default climb (Table 2, degree 4)")
    print(
        f"{'solver':<14} {'derivatives':<11} {'wall (median)':>14} {'spread':>16} {'runs':>5} "
        f"{'success':>8} {'iter':>6} {'rounds':>6} {'fun/jac evals':>14} {'cost J':>9}"
    )
    for r in solves:
        ev_s = f"{r['evaluations'].get('nfev', 0)}/{r['evaluations'].get('njev', 0)}"
        print(
            f"{r['solver']:<14} {r['derivatives']:<11} {r['wall_median_s']:>12.2f} s "
            f"{r['wall_min_s']:>6.1f}-{r['wall_max_s']:<6.1f} s {r['repeat']:>4} "
            f"{str(r['success']):>8} {r['iterations']:>6} {r['rounds']:>6} {ev_s:>14} "
            f"{r['cost']:>9.2f}"
        )
    by = {(r["solver"], r["derivatives"]): r for r in solves}
    ratio = None
    if ("trust-constr", "fd") in by:
        ratio = (
            by[("trust-constr", "fd")]["wall_median_s"]
            / by[("trust-constr", "analytic")]["wall_median_s"]
        )
        print(f"finite differences / analytic (trust-constr): {ratio:.2f}x wall time")
    out = {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "cpus": os.cpu_count(),
            "python": sys.version.split()[0],
        },
        "versions": {
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "pin": pin.__version__,
            "rabbit_pin": rp.__version__,
        },
        "quick": args.quick,
        "results": dyn,
        "evaluation": ev,
        "reference": ref,
        "solves": solves,
        "fd_over_analytic": ratio,
    }
    with open(args.json, "w") as fh:
        json.dump(out, fh, indent=1)
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
