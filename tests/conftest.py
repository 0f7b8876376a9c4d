"""Shared fixtures: the robots, the independent reference model, seeded random generators and
the solved gaits that several test files use, each solved once per session.

Plain helper functions (Table 2's postures, random states, finite differences) are in
``helpers.py``; bad-URDF edits in ``urdf_edits.py``; the five-link walker's URDF writer in
``five_link_urdf.py``; the sympy reference model in ``reference_model.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from five_link_urdf import write_five_link_urdf
from hypothesis import HealthCheck, settings
from reference_model import ReferenceBiped, reference_biped

import rabbit_pin as rp
from rabbit_pin.cli import main

#: Property tests (hypothesis): the same examples every run (``derandomize``), few of them, no
#: deadline (the machine is shared) and no example database written into the repository.
settings.register_profile(
    "rabbit_pin",
    max_examples=25,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
settings.load_profile("rabbit_pin")


# ---------------------------------------------------------------------- robots and references
@pytest.fixture(scope="session")
def robot() -> rp.Biped:
    """RABBIT (models/rabbit.urdf)."""
    return rp.load_rabbit()


@pytest.fixture(scope="session")
def bolt() -> rp.Biped:
    """Bolt from example-robot-data, reduced to the sagittal plane (the built-in spec)."""
    return rp.load_biped("bolt")


@pytest.fixture(scope="session")
def walker_urdf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The five-link HZD walker's URDF (``five_link_urdf.py``), written once."""
    return write_five_link_urdf(tmp_path_factory.mktemp("walker") / "hzd_walker.urdf")


@pytest.fixture(scope="session")
def lopsided(tmp_path_factory: pytest.TempPathFactory) -> rp.Biped:
    """RABBIT with a 0.45 m right tibia: the two stances give different bodies (every other
    robot here has identical legs, where dropping a stance argument changes nothing)."""
    text = (Path(__file__).parent.parent / "models" / "rabbit.urdf").read_text()
    i = text.index('<joint name="right_foot_joint"')
    text = text[:i] + text[i:].replace('xyz="0 0 -0.4"', 'xyz="0 0 -0.45"', 1)
    path = tmp_path_factory.mktemp("lopsided") / "lopsided.urdf"
    path.write_text(text)
    return rp.load_rabbit(path)


@pytest.fixture(scope="session")
def ref() -> ReferenceBiped:
    """The independent sympy model of RABBIT (``reference_model.py``)."""
    return reference_biped()


@pytest.fixture
def work(tmp_path, monkeypatch) -> Path:
    """The test's own temporary folder as the working directory (a module may add files)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh seeded generator per test (the same numbers in every run)."""
    return np.random.default_rng(20240521)


# ---------------------------------------------------------------------- solved gaits (once)
@pytest.fixture(scope="session")
def paper(robot) -> rp.Solution:
    """The paper's climb by SLSQP (a few seconds): a converged, non-periodic step."""
    return rp.solve(rp.ClimbProblem(), robot, solver="SLSQP")


@pytest.fixture(scope="session")
def default_climb(tmp_path_factory):
    """``rabbit-pin climb`` (the README's default climb, with figures): (exit code, the loaded
    Solution, its output directory)."""
    out = tmp_path_factory.mktemp("climb")
    code = main(["climb", "--output", str(out), "-q"])
    return code, rp.Solution.load(out), out


@pytest.fixture(scope="session")
def exact(tmp_path_factory):
    """The CLI's exact periodic climb (what the README quotes): (problem, Solution)."""
    out = tmp_path_factory.mktemp("exact")
    args = ["climb", "--exact", "--hip-back", "0.4", "--degree", "6", "--solver", "SLSQP"]
    assert main([*args, "--output", str(out), "-q", "--no-figures"]) in (0, 2)
    sol = rp.Solution.load(out)
    assert sol.problem.zero_dynamics == "exact" and sol.problem.periodic
    return sol.problem, sol
