"""Closed-loop simulation of solved gaits: the rigid hybrid model (:mod:`.rigid`, with
unilateral contact and the return map), the reference it tracks (:mod:`.reference`), and the
``simulation.json`` files (:mod:`.files`). The MuJoCo engine (:mod:`rabbit_pin.mujoco`) is the
second engine beside it."""

from .files import SIMULATION_FORMAT, read_simulation, write_simulation
from .reference import Reference
from .rigid import (
    ARM_FRACTION,
    DEFAULT_OMEGA,
    MAX_STEP_FACTOR,
    Simulator,
    StepReport,
    stability,
)

__all__ = [
    "ARM_FRACTION",
    "DEFAULT_OMEGA",
    "MAX_STEP_FACTOR",
    "SIMULATION_FORMAT",
    "Reference",
    "Simulator",
    "StepReport",
    "read_simulation",
    "stability",
    "write_simulation",
]
