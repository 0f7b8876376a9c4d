"""Seeds and worker counts, varied and compared (issue #30): the seed moves the random starts
of the multi-start and nothing else; the number of workers changes nothing."""

from __future__ import annotations

import numpy as np
import pytest

import rabbit_pin as rp

#: The multi-start's deterministic starts (bent straight lines) come first; with five starts
#: the fifth is the one seeded random start.
STARTS = 5


def _records(sol: rp.Solution) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "time"} for r in sol.solver["starts"]]


@pytest.fixture(scope="module")
def solves(robot):
    """The climb on 11 samples with five starts: seed 0 on one worker and on two, seed 5 on
    two."""
    problem = rp.ClimbProblem(samples=11, dense_factor=2)
    return {
        (seed, workers): rp.solve(problem, robot, starts=STARTS, seed=seed, workers=workers)
        for seed, workers in ((0, 1), (0, 2), (5, 2))
    }


def test_the_number_of_workers_changes_nothing(solves):
    """One worker or two: the same starts, each with the same record, and the same optimum."""
    one, two = solves[0, 1], solves[0, 2]
    assert _records(one) == _records(two)
    np.testing.assert_array_equal(one.coefficients, two.coefficients)
    assert one.cost == two.cost and one.metrics == two.metrics and one.message == two.message


def test_the_seed_moves_the_random_start_and_only_it(solves):
    """Seeds 0 and 5: the four bent lines solve exactly alike, the seeded fifth start does
    not (it starts elsewhere, so its path differs), and both solves end at the same optimum."""
    a, b = _records(solves[0, 2]), _records(solves[5, 2])
    assert len(a) == len(b) == STARTS
    assert a[:4] == b[:4]
    assert a[4] != b[4], "the seed did not change the random start"
    assert solves[0, 2].success and solves[5, 2].success
    assert solves[5, 2].cost == pytest.approx(solves[0, 2].cost, rel=1e-6)


def test_the_cli_passes_its_seed_and_workers_to_the_solve(solves, tmp_path):
    """``rabbit-pin climb --starts 5 --seed 5 --workers 1`` on the same problem: its starts
    are the library's seed-5 starts (on two workers)."""
    import json

    from rabbit_pin.cli import main

    args = ["climb", "--samples", "11", "--dense-factor", "2", "--starts", str(STARTS)]
    args += ["--seed", "5", "--workers", "1", "--no-figures", "-q", "--output", str(tmp_path)]
    assert main(args) == 0
    saved = json.loads((tmp_path / "solution.json").read_text())["solver"]["starts"]
    assert [{k: v for k, v in r.items() if k != "time"} for r in saved] == _records(solves[5, 2])
