"""Time the dynamics evaluations and the solve on RABBIT.

    python benchmarks/run.py [--quick] [--json PATH]

Sections (each figure the median of repeated runs, with min-max spread):

1. raw Pinocchio calls (rnea, crba, aba, computeRNEADerivatives, a frame Jacobian);
2. the project's contact inverse dynamics per sample and over N = 1, 10, 100, 1000 samples, with
   and without derivatives, as a ratio to a bare ``pin.rnea`` call timed in the same run;
   2b. the simulator's single-sample path (``benchmarks/single_sample.py``'s rows: contact
   inverse dynamics and forward dynamics of one sample, targets <= 10 x rnea);
3. one full evaluation of the default climb's cost, constraints and their Jacobians;
4. whole solves as the CLI runs them: the default climb (multi-start, the trust-region SQP's
   certificate), trust-constr's, SLSQP, one start, the calibration problems, the periodic and
   exact steps, the
   exact mode's verdict on Table 2, finite differences (wall time, iterations, cost, success);
5. an independent baseline: the same inverse dynamics through the sympy model the tests use;
7. the yardstick F (41 calls of ``pin.computeRNEADerivatives`` on the robot's own model) and the
   rows: ``path_rows`` with its Jacobian at the default climb's 41 samples, its parts, and the
   cost with its gradient, in F and in seconds (docs/benchmarks.md explains F);
8. re-planning: the issue's 12 pairs (rise, tread, duration one step from the 20 cm and the
   10 cm optima), the cold default solve against the warm re-solve from the neighbour's
   Solution, in F and in seconds, with iterations, evaluations and whether the warm one
   reached the cold optimum.

``--quick`` (under a minute) uses fewer repetitions and solves only the default climb, once;
the full run solves every case three times, alternating (a few minutes); ``--atlas`` adds
6. the 55-point RABBIT atlas on 2 workers.
``--replan`` runs section 8 alone (key ``replanning``, the file's other contents kept).
``--rows`` runs section 7 alone and writes it under the JSON's ``rows`` key, keeping the
file's other contents; ``--rows --against REV`` also times the package at git revision REV in
the same process, alternating with this checkout's, so that both are measured under the same
load; ``--timer thread`` times by the thread's CPU time (key ``rows_thread``). The JSON holds
the machine, Python, numpy, scipy and pin versions.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import numpy as np
import pinocchio as pin
import scipy

import rabbit_pin as rp
from rabbit_pin.formulations import TimePolynomial
from rabbit_pin.problem import ClimbProblem
from rabbit_pin.solver.driver import solve
from rabbit_pin.solver.starts import initial_guess

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from reference_model import ReferenceBiped  # noqa: E402  (the tests' independent model)
from single_sample import print_rows, single_sample_rows  # noqa: E402  (this directory)
from threadpoolctl import threadpool_limits  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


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


#: Section 4: whole solves, as the CLI runs them (name, problem builder, solve arguments).
def solve_cases(robot) -> list[tuple]:
    cal = dict(limits=rp.Limits(clearance_ramp=0.025))
    return [
        ("climb (default: 2 starts, the trust-region SQP certifies)", ClimbProblem(), {}),
        ("climb --solver trust-constr", ClimbProblem(), {"solver": "trust-constr"}),
        ("climb --solver SLSQP", ClimbProblem(), {"solver": "SLSQP"}),
        ("climb --starts 1 (one start, certified)", ClimbProblem(), {"starts": 1}),
        ("climb --starts 1 --solver SLSQP", ClimbProblem(), {"starts": 1, "solver": "SLSQP"}),
        (
            "climb --starts 1 --no-sqp-first (the SQP's rounds alone)",
            ClimbProblem(),
            {"starts": 1, "sqp_first": False},
        ),
        (
            "climb --starts 1 --no-sqp-first --solver trust-constr",
            ClimbProblem(),
            {"starts": 1, "sqp_first": False, "solver": "trust-constr"},
        ),
        ("walk (level step, default)", rp.stair_problem(robot, rise=0.0), {}),
        ("descend (default)", rp.stair_problem(robot, rise=-0.2), {}),
        (
            "climb --clearance-ramp 0.05 (starts solved again)",
            ClimbProblem(limits=rp.Limits(clearance_ramp=0.05)),
            {},
        ),
        ("calibration, 41 samples", ClimbProblem(dense_factor=1, **cal), {}),
        ("calibration, dense grid", ClimbProblem(**cal), {}),
        (
            "periodic --solver SLSQP",
            rp.stair_problem(robot, hip_back=0.4, degree=6, periodic=True),
            {"solver": "SLSQP"},
        ),
        (
            "exact periodic --solver SLSQP",
            rp.stair_problem(robot, hip_back=0.4, degree=6, zero_dynamics="exact"),
            {"solver": "SLSQP"},
        ),
        (
            "climb --exact (Table 2: the verdict)",
            rp.stair_problem(robot, zero_dynamics="exact"),
            {},
        ),
        (
            "climb --starts 1, finite differences",
            ClimbProblem(),
            {"starts": 1, "derivatives": "fd"},
        ),
    ]


def solve_rows(robot, quick: bool) -> list[dict]:
    """Section 4: whole solves; the repetitions alternate between the cases (so a change of
    load hits every case alike)."""
    cases = solve_cases(robot)[: 1 if quick else None]
    repeats = 1 if quick else 3
    walls: dict[int, list] = {i: [] for i in range(len(cases))}
    solve_walls: dict[int, list] = {i: [] for i in range(len(cases))}
    sols: dict[int, object] = {}
    for rep in range(repeats):
        for i, (name, problem, kwargs) in enumerate(cases):
            if rep and kwargs.get("derivatives") == "fd":
                continue  # the finite-difference comparison (~2 min a solve) runs once
            start = time.perf_counter()
            sols[i] = solve(problem, robot, **kwargs)
            walls[i].append(time.perf_counter() - start)
            solve_walls[i].append(sols[i].wall_time)
            print(f"  {name}: {walls[i][-1]:.2f} s", file=sys.stderr, flush=True)
    out = []
    for i, (name, _, kwargs) in enumerate(cases):
        sol = sols[i]
        out.append(
            {
                "case": name,
                "solver": sol.solver["method"],
                "derivatives": sol.solver["derivatives"],
                "starts": kwargs.get("starts", "default"),
                "repeat": len(walls[i]),
                "wall_median_s": float(np.median(walls[i])),
                "wall_min_s": float(min(walls[i])),
                "wall_max_s": float(max(walls[i])),
                # the solve alone (Solution.wall_time: starts, optimizer, certificate), without
                # the dense-grid report the call then computes (unless computed meanwhile)
                "solve_median_s": float(np.median(solve_walls[i])),
                "solve_min_s": float(min(solve_walls[i])),
                "solve_max_s": float(max(solve_walls[i])),
                "certified_early": bool(sol.solver.get("certified_early", False)),
                "initial_guess_s": float(sol.solver.get("initial_guess_time", 0.0)),
                "success": bool(sol.success),
                "message": sol.message,
                "iterations": int(sol.iterations),
                "certificate_iterations": int(
                    sum(r["iterations"] for r in sol.solver.get("rounds", []) if r.get("certify"))
                ),
                "rounds": len(sol.solver.get("rounds", [])),
                "evaluations": sol.evaluations,
                "cost": float(sol.cost),
                "max_violation": float(sol.metrics["max_violation"]),
            }
        )
    return out


def _iterations(r: dict) -> str:
    """'starts + certificate' iterations, or the total when there was no certificate."""
    c = r.get("certificate_iterations", 0)
    return f"{r['iterations'] - c}+{c}" if c else str(r["iterations"])


def atlas_row(workers: int) -> dict:
    """The 55-point RABBIT atlas (rise 0..0.25 m x T 0.4..0.8 s) on ``workers`` processes."""
    import tempfile

    spec = rp.SweepSpec(
        axes={"rise": list(np.linspace(0, 0.25, 11)), "duration": list(np.linspace(0.4, 0.8, 5))},
        timeout=300.0,
    )
    with tempfile.TemporaryDirectory() as d:
        start = time.perf_counter()
        rows = rp.run_sweep(spec, d, workers=workers)
        wall = time.perf_counter() - start
    return {
        "points": len(rows),
        "feasible": int(sum(r["success"] for r in rows)),
        "wall_s": wall,
        "workers": workers,
        "rows": [
            {k: r.get(k) for k in ("rise", "duration", "success", "cost", "start")} for r in rows
        ],
    }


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


# ---------------------------------------------------------------------- 7. F and the rows
#: F's calls: one per sample of the default climb's grid (``ClimbProblem().samples``).
F_CALLS = 41
#: The issue's target for path_rows with its Jacobian at the 41 samples [F].
ROWS_TARGET_F = 3.0
#: The modules section 7 reaches into, of this checkout or of another revision.
PACKAGE_MODULES = (
    "rabbit_pin",
    "rabbit_pin.formulations",
    "rabbit_pin.limits",
    "rabbit_pin.motion",
    "rabbit_pin.model.dynamics",
    "rabbit_pin.solver.starts",
)


def yardstick_call(robot):
    """F, the yardstick: 41 calls of ``pin.computeRNEADerivatives`` on the robot's own model
    (nv = 7 for RABBIT), each at its own seeded random state (x, v, a)."""
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    states = [tuple(rng.uniform(-1.0, 1.0, model.nv) for _ in range(3)) for _ in range(F_CALLS)]
    derivatives = pin.computeRNEADerivatives

    def call():
        for x, v, a in states:
            derivatives(model, data, x, v, a)

    return call


def _package_modules() -> dict:
    return {
        k: m for k, m in sys.modules.items() if k == "rabbit_pin" or k.startswith("rabbit_pin.")
    }


@contextlib.contextmanager
def active_package(modules: dict):
    """``modules`` are the rabbit_pin package in sys.modules meanwhile (an import inside the
    timed code then finds its own revision's module)."""
    saved = _package_modules()
    for k in saved:
        del sys.modules[k]
    sys.modules.update(modules)
    try:
        yield
    finally:
        for k in _package_modules():
            del sys.modules[k]
        sys.modules.update(saved)


def load_revision(revision: str, into: Path) -> dict:
    """The rabbit_pin package (and models/) at git ``revision``, copied under ``into`` and
    imported beside this checkout's, which stays the one in sys.modules: {name: module}."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", revision, "rabbit_pin", "models"],
        capture_output=True,
        check=True,
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    with active_package({}):
        sys.path.insert(0, str(into))
        try:
            for name in PACKAGE_MODULES:
                importlib.import_module(name)
        finally:
            sys.path.remove(str(into))
        return _package_modules()


def row_parts(modules: dict, z: np.ndarray) -> dict:
    """Section 7's calls on one revision of the package, at the default climb's decision
    vector z: path_rows with its Jacobian at the 41 samples and its parts, and the cost with
    its gradient (the cache cleared: the real work)."""
    rp_, limits, motion = (
        modules[k] for k in ("rabbit_pin", "rabbit_pin.limits", "rabbit_pin.motion")
    )
    robot = rp_.load_rabbit()
    tr = modules["rabbit_pin.formulations"].TimePolynomial(robot, rp_.stair_problem(robot))
    problem, stance = tr.problem, tr.problem.stance
    s = tr.samples(z, jac=True)
    idd = robot.inverse_dynamics(s.q, s.dq, s.ddq, stance, derivatives=True)
    dynamics = modules["rabbit_pin.model.dynamics"]
    if hasattr(motion, "chain_all"):  # (grf, tau) at once, as its Dynamics.along does
        _, partials = dynamics.inverse_dynamics_partials(robot, s.q, s.dq, s.ddq, stance)

        def chain_rule():
            motion.chain_all(partials, s)

    else:

        def chain_rule():
            motion.chain(idd.dtau_dq, idd.dtau_dv, idd.dtau_da, s)
            motion.chain(idd.dgrf_dq, idd.dgrf_dv, idd.dgrf_da, s)

    def cost():
        tr.clear_cache()
        tr.cost(z, gradient=True)

    return {
        "path_rows + Jacobian": lambda: tr.path_rows(z),
        "samples (q, dq, ddq, d/dx)": lambda: tr.samples(z, jac=True),
        "dynamics with derivatives": lambda: robot.inverse_dynamics(
            s.q, s.dq, s.ddq, stance, derivatives=True
        ),
        "chain rule (tau, grf)": chain_rule,
        "clearance rows + Jacobian": lambda: limits._clearance_rows(robot, problem, s, True),
        "cost + gradient (16 nodes)": cost,
    }


#: The parts of "path_rows + Jacobian" (its "rest" is what they leave).
ROW_PARTS = (
    "samples (q, dq, ddq, d/dx)",
    "dynamics with derivatives",
    "chain rule (tau, grf)",
    "clearance rows + Jacobian",
)


def _commit() -> str:
    head = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    ).stdout.strip()
    dirty = subprocess.run(
        ["git", "-C", str(ROOT), "status", "--porcelain", "--", "rabbit_pin", "benchmarks/*.py"],
        capture_output=True,
        text=True,
    ).stdout.strip()
    return head + ("+uncommitted" if dirty else "")


#: Section 7's clocks: wall time (the issue's F), or the thread's CPU time, which leaves out
#: the time other processes hold the core (steadier on a loaded machine).
TIMERS = {"wall": time.perf_counter, "thread": time.thread_time}


def rows_section(
    repeat: int, scale: float, against: str | None = None, timer: str = "wall"
) -> dict:
    """Section 7: F and the rows, in F and in seconds; with ``against``, the package at that
    git revision too, timed in the same process. Each of ``repeat`` rounds times every call of
    each revision (their order alternating between rounds), each timing right after one of F,
    so that a change of load hits both alike: a figure is the median over the rounds, and its
    ratio the median of its ratios to the F timed just before it."""
    versions = {"this checkout": _package_modules()}
    with contextlib.ExitStack() as stack:
        if against:
            tmp = Path(stack.enter_context(tempfile.TemporaryDirectory()))
            versions[against] = load_revision(against, tmp)
        robot = rp.load_rabbit()
        z = initial_guess(TimePolynomial(robot, rp.stair_problem(robot)))
        calls = {}
        for name, modules in versions.items():
            with active_package(modules):
                calls[name] = row_parts(modules, z)
        f_call, clock = yardstick_call(robot), TIMERS[timer]
        n_f, n_rows = max(2, int(20 * scale)), max(2, int(20 * scale))
        f_times = {v: {k: [] for k in c} for v, c in calls.items()}
        times = {v: {k: [] for k in c} for v, c in calls.items()}
        order = list(versions)
        with threadpool_limits(1):  # as in solve()
            for r in range(repeat):
                for v in order if r % 2 == 0 else order[::-1]:
                    with active_package(versions[v]):
                        for k, fn in calls[v].items():
                            f_times[v][k].append(timeit.timeit(f_call, clock, number=n_f) / n_f)
                            times[v][k].append(timeit.timeit(fn, clock, number=n_rows) / n_rows)
    every_f = np.concatenate([np.array(t) for parts in f_times.values() for t in parts.values()])
    out = {
        "commit": _commit(),
        "date": time.strftime("%Y-%m-%d"),
        "command": "python benchmarks/run.py " + " ".join(sys.argv[1:]),
        "timer": timer,
        "F": {**_spread(every_f), "calls": F_CALLS, "nv": int(robot.model.nv), "number": n_f},
        "target_F": ROWS_TARGET_F,
        "number": n_rows,
        "versions": {},
    }
    for v, parts in times.items():
        rows = {k: _spread(np.array(t), np.array(f_times[v][k])) for k, t in parts.items()}
        total = np.array(parts["path_rows + Jacobian"])
        rest = total - sum(np.array(parts[k]) for k in ROW_PARTS)
        round_f = np.median([f_times[v][k] for k in (*ROW_PARTS, "path_rows + Jacobian")], axis=0)
        rows["rest of path_rows"] = _spread(rest, round_f)
        out["versions"][v] = rows
    return out


def _spread(t: np.ndarray, F: np.ndarray | None = None) -> dict:
    """Median, min and max of timings t [s]; with the F timed before each, the median ratio."""
    out = {"median_s": float(np.median(t)), "min_s": float(t.min()), "max_s": float(t.max())}
    out["repeat"] = len(t)
    if F is not None:
        out["ratio_to_F"] = float(np.median(t / F))
    return out


def print_rows_section(sec: dict) -> None:
    F = sec["F"]
    print(
        f"\n7. Rows of the default climb in F = {_fmt(F['median_s'])} ({F['calls']} x "
        f"computeRNEADerivatives, nv = {F['nv']}; {_fmt(F['min_s'])} - {_fmt(F['max_s'])}), "
        f"{sec['timer']} time, commit {sec['commit']}"
    )
    names = list(sec["versions"])
    print(f"{'call':<34}" + "".join(f" {v[:22]:>22}" for v in names))
    order = ["path_rows + Jacobian", *ROW_PARTS, "rest of path_rows", "cost + gradient (16 nodes)"]
    for k in order:
        label = k if k in ("path_rows + Jacobian", "cost + gradient (16 nodes)") else "  " + k
        cells = []
        for v in names:
            r = sec["versions"][v][k]
            cells.append(f"{r['ratio_to_F']:7.2f} F {_fmt(r['median_s']):>11}")
        print(f"{label:<34}" + "".join(f" {c:>22}" for c in cells))
    total = sec["versions"]["this checkout"]["path_rows + Jacobian"]["ratio_to_F"]
    verdict = "met" if total <= sec["target_F"] else "MISSED"
    print(f"target: path_rows + Jacobian <= {sec['target_F']:g} F: {verdict}")


#: 8. Re-planning (issue #26): the twelve pairs, from the 20 cm / 40 cm / 0.5 s optimum and from
#: the 10 cm one. A warm re-solve that ends at another cost than the cold one (beyond
#: SAME_OPTIMUM relative) or falls back cold is a failure, reported as such.
BASE = {"rise": 0.2, "tread": 0.4, "duration": 0.5}
LOW = {"rise": 0.1, "tread": 0.4, "duration": 0.5}
PAIRS = [
    (BASE, {"rise": 0.19}),
    (BASE, {"rise": 0.21}),
    (BASE, {"rise": 0.25}),
    (BASE, {"tread": 0.38}),
    (BASE, {"tread": 0.42}),
    (BASE, {"duration": 0.49}),
    (BASE, {"duration": 0.51}),
    (BASE, {"duration": 0.6}),
    (LOW, {"rise": 0.09}),
    (LOW, {"rise": 0.11}),
    (LOW, {"rise": 0.15}),
    (LOW, {"rise": 0.0}),
]
#: The warm optimum is the cold one when their costs agree to this (relative).
SAME_OPTIMUM = 1e-6


def timed(fn, repeat: int):
    """(the last result, the median wall time [s]) of ``repeat`` calls."""
    out, times = None, []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return out, float(np.median(times))


def replanning_rows(robot, repeat: int = 3) -> dict:
    """The cold and warm solves of :data:`PAIRS`, with F measured in between."""
    F = float(np.median(timeit.repeat(yardstick_call(robot), repeat=15, number=10)) / 10)
    neighbours = {}
    for base in (BASE, LOW):
        sol, t = timed(lambda b=base: rp.solve(rp.stair_problem(robot, **b), robot), repeat)
        neighbours[tuple(base.items())] = sol
    rows = []
    for base, change in PAIRS:
        nb = neighbours[tuple(base.items())]
        problem = rp.stair_problem(robot, **{**base, **change})
        cold, t_cold = timed(lambda p=problem: rp.solve(p, robot), repeat)
        warm, t_warm = timed(lambda p=problem, n=nb: rp.solve(p, robot, initial=n), repeat)
        same = (
            warm.success == cold.success
            and abs(warm.cost - cold.cost) <= SAME_OPTIMUM * abs(cold.cost)
            and "warm re-solve" in warm.message
            and "solved cold" not in warm.message
        )
        rows.append(
            {
                "from": base,
                "change": change,
                "cold": {"s": t_cold, "F": t_cold / F, "cost": cold.cost,
                         "success": cold.success, "iterations": cold.iterations,
                         "evaluations": cold.evaluations},
                "warm": {"s": t_warm, "F": t_warm / F, "cost": warm.cost,
                         "success": warm.success, "iterations": warm.iterations,
                         "evaluations": warm.evaluations, "message": warm.message},
                "same_optimum": bool(same),
            }
        )  # fmt: skip
    warm_F = [r["warm"]["F"] for r in rows]
    return {
        "F_s": F,
        "pairs": rows,
        "warm_median_F": float(np.median(warm_F)),
        "warm_worst_F": float(np.max(warm_F)),
        "cold_median_F": float(np.median([r["cold"]["F"] for r in rows])),
        "same_optimum": int(sum(r["same_optimum"] for r in rows)),
    }


def print_replanning(out: dict) -> None:
    F = out["F_s"]
    print("\n8. Re-planning: the issue's 12 pairs, cold against warm from the neighbour's Solution")
    print(f"F = {F * 1e3:.3f} ms (41 x computeRNEADerivatives, median)")
    print(f"{'pair':28s} {'cold F':>8s} {'cold s':>7s} {'warm F':>8s} {'warm s':>7s} "
          f"{'it':>4s} {'J cold':>11s} {'J warm':>11s}  same")  # fmt: skip
    for r in out["pairs"]:
        name = ", ".join(f"{k} {v:g}" for k, v in r["change"].items())
        name += f" (from {r['from']['rise']:g} m)"
        c, w = r["cold"], r["warm"]
        print(f"{name:28s} {c['F']:8.0f} {c['s']:7.3f} {w['F']:8.0f} {w['s']:7.3f} "
              f"{w['iterations']:4d} {c['cost']:11.4f} {w['cost']:11.4f}  "
              f"{'yes' if r['same_optimum'] else 'NO'}")  # fmt: skip
    print(
        f"warm: median {out['warm_median_F']:.0f} F, worst {out['warm_worst_F']:.0f} F; cold "
        f"median {out['cold_median_F']:.0f} F; the cold optimum reached warm in "
        f"{out['same_optimum']} of {len(out['pairs'])} pairs"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, one solve (< 1 min)")
    ap.add_argument("--json", default="benchmarks/results.json", help="where to write JSON")
    ap.add_argument("--atlas", action="store_true", help="also time the 55-point atlas")
    ap.add_argument(
        "--rows", action="store_true", help="only F and the rows (section 7), merged into --json"
    )
    ap.add_argument(
        "--against", metavar="REV", help="with --rows: also time the package at git revision REV"
    )
    ap.add_argument(
        "--timer",
        choices=tuple(TIMERS),
        default="wall",
        help="with --rows: wall time, or the thread's CPU time (written under 'rows_thread')",
    )
    ap.add_argument(
        "--replan", action="store_true", help="only section 8 (re-planning), merged into --json"
    )
    args = ap.parse_args(argv)
    repeat, scale = (5, 0.2) if args.quick else (15, 1.0)
    if args.replan:
        sec = replanning_rows(rp.load_rabbit(), 1 if args.quick else 3)
        print_replanning(sec)
        path = Path(args.json)
        data = json.loads(path.read_text()) if path.exists() else {}
        data["replanning"] = sec
        path.write_text(json.dumps(data, indent=1))
        print(f"wrote the re-planning section into {args.json}")
        return 0
    if args.rows:
        sec = rows_section(repeat, scale, args.against, args.timer)
        print_rows_section(sec)
        path = Path(args.json)
        data = json.loads(path.read_text()) if path.exists() else {}
        data["rows" if args.timer == "wall" else f"rows_{args.timer}"] = sec
        path.write_text(json.dumps(data, indent=1))
        print(f"wrote the rows into {args.json}")
        return 0
    robot = rp.load_rabbit()
    dyn = dynamics_rows(robot, repeat, scale)
    base = dyn["pin.rnea"]["median_s"]
    print_table("1-2. Pinocchio calls and contact inverse dynamics", dyn, base)
    print("\n2b. Single-sample pinned dynamics (the simulator's path; benchmarks/single_sample.py)")
    single = single_sample_rows(robot, repeat, scale)
    print_rows(single)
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
    rows = rows_section(repeat, scale)
    print_rows_section(rows)
    solves = solve_rows(robot, args.quick)
    print("\n4. Whole solves (median of the alternating repetitions; min-max spread)")
    print(
        f"{'case':<52} {'call (median)':>13} {'spread':>15} {'solve':>8} {'spread':>13} "
        f"{'starts':>7} {'success':>8} {'iter':>9} {'cost J':>10}"
    )
    for r in solves:
        print(
            f"{r['case']:<52} {r['wall_median_s']:>11.2f} s "
            f"{r['wall_min_s']:>6.2f}-{r['wall_max_s']:<6.2f} s {r['solve_median_s']:>6.2f} s "
            f"{r['solve_min_s']:>5.2f}-{r['solve_max_s']:<5.2f} s {r['initial_guess_s']:>5.2f} s "
            f"{str(r['success']):>8} {_iterations(r):>9} {r['cost']:>10.2f}"
        )
    print(
        "call: the whole rp.solve() call; solve: its Solution.wall_time (starts, optimizer and "
        "certificate, without the dense-grid report); starts: the multi-start (and guesses)"
    )
    by = {r["case"]: r for r in solves}
    ratio = None
    fd = "climb --starts 1, finite differences"
    one = "climb --starts 1 --no-sqp-first --solver trust-constr"
    if fd in by and one in by:
        ratio = by[fd]["wall_median_s"] / by[one]["wall_median_s"]
        print(f"finite differences / analytic (trust-constr's rounds alone): {ratio:.2f}x wall")
    replanning = replanning_rows(robot, 1 if args.quick else 3)
    print_replanning(replanning)
    atlas = None
    if args.atlas:
        atlas = atlas_row(2)
        print(
            f"\n6. The 55-point atlas on 2 workers: {atlas['wall_s']:.1f} s, "
            f"{atlas['feasible']} of {atlas['points']} feasible"
        )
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
        "single_sample": single,
        "evaluation": ev,
        "reference": ref,
        "rows": rows,
        "solves": solves,
        "fd_over_analytic": ratio,
        "atlas": atlas,
        "replanning": replanning,
    }
    with open(args.json, "w") as fh:
        json.dump(out, fh, indent=1)
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
