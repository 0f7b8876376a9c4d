"""Time the dynamics evaluations on RABBIT: raw Pinocchio calls and the contact inverse dynamics.

    python benchmarks/run.py [--quick] [--json PATH]

Prints a table (median and spread of repeated runs, per call and per sample, and as a ratio to a
bare ``pin.rnea`` call measured in the same run) and writes JSON with the machine and versions.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import timeit

import numpy as np
import pinocchio as pin
import scipy

import rabbit_pin as rp


def measure(fn, repeat: int, number: int) -> dict:
    times = np.array(timeit.repeat(fn, repeat=repeat, number=number)) / number
    return {
        "median_s": float(np.median(times)),
        "min_s": float(times.min()),
        "max_s": float(times.max()),
        "repeat": repeat,
        "number": number,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (< 1 minute)")
    ap.add_argument("--json", default="benchmarks/results.json", help="where to write JSON")
    args = ap.parse_args(argv)
    repeat, scale = (5, 0.2) if args.quick else (15, 1.0)
    robot = rp.load_rabbit()
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.5, 0.5, (1000, 5))
    dq, ddq = rng.normal(size=(2, 1000, 5))
    x = robot.configuration(q[0])
    v, a = robot.velocity(q[0], dq[0]), robot.acceleration(q[0], dq[0], ddq[0])
    fid = model.getFrameId("right_foot")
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
            num = n(max(2, 4000 // N))
            rows[name] = measure(
                lambda qs=qs, dqs=dqs, ddqs=ddqs, deriv=deriv: robot.inverse_dynamics(
                    qs, dqs, ddqs, derivatives=deriv
                ),
                repeat,
                num,
            )
            rows[name]["samples"] = N
    base = rows["pin.rnea"]["median_s"]
    print(f"{'call':<40} {'median':>11} {'per sample':>11} {'x rnea':>8} {'spread':>18}")
    for name, r in rows.items():
        per = r["median_s"] / r.get("samples", 1)
        r["per_sample_s"] = per
        r["ratio_to_rnea"] = per / base
        spread = f"{r['min_s'] * 1e6:.1f}-{r['max_s'] * 1e6:.1f} us"
        print(
            f"{name:<40} {r['median_s'] * 1e6:9.2f}us {per * 1e6:9.2f}us "
            f"{per / base:8.2f} {spread:>18}"
        )
    out = {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "python": sys.version.split()[0],
        },
        "versions": {
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "pin": pin.__version__,
            "rabbit_pin": rp.__version__,
        },
        "quick": args.quick,
        "results": rows,
    }
    with open(args.json, "w") as fh:
        json.dump(out, fh, indent=1)
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
