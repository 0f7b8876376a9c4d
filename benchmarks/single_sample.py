"""Single-sample pinned dynamics (rabbit_pin.model.pinned) against a bare pin.rnea and batches.

    PYTHONPATH=. python benchmarks/single_sample.py

Prints the best of 3 x 20 000 calls per function, at one state of RABBIT (left stance).
"""

from __future__ import annotations

import timeit

import numpy as np
import pinocchio as pin

import rabbit_pin as rp
from rabbit_pin.model.dynamics import mass_matrix
from rabbit_pin.model.pinned import PinnedStance


def best(f, n: int) -> float:
    return min(timeit.repeat(f, number=n, repeat=3)) / n


def main() -> None:
    robot = rp.load_rabbit()
    p = PinnedStance(robot, "left")
    q, dq, ddq, u = np.full(5, 0.1), np.full(5, 0.5), np.full(5, 0.3), np.ones(4)
    x, v = robot.configuration(q), robot.velocity(q, dq)
    a = np.zeros(robot.model.nv)
    model, data = robot.model, robot.data
    n = 20000
    rnea = best(lambda: pin.rnea(model, data, x, v, a), n)
    rows = [
        ("pin.rnea", rnea),
        ("PinnedStance.inverse (tau, grf)", best(lambda: p.inverse(q, dq, ddq), n)),
        ("PinnedStance.terms (M, H, G, g0)", best(lambda: p.terms(q, dq), n)),
        ("PinnedStance.forward (ddq, grf)", best(lambda: p.forward(q, dq, u), n)),
        (
            "robot.inverse_dynamics, one sample",
            best(lambda: robot.inverse_dynamics(q, dq, ddq, "left"), 2000),
        ),
        (
            "mass_matrix + inverse_dynamics(q, dq, 0)",
            best(
                lambda: (
                    mass_matrix(robot, q[None], "left"),
                    robot.inverse_dynamics(q, dq, np.zeros(5), "left"),
                ),
                2000,
            ),
        ),
    ]
    for name, t in rows:
        print(f"{name:<42} {1e6 * t:8.2f} us  {t / rnea:6.1f} x rnea")


if __name__ == "__main__":
    main()
