"""Transcriptions of a step behind one protocol (:class:`~.base.Formulation`).

* :class:`~.time_polynomial.TimePolynomial`: the paper's polynomials in time (zero-dynamics
  modes "bound" and "collocation", optionally periodic);
* :class:`~.phase.PhaseFormulation`: virtual constraints in a phase variable with the zero
  dynamics integrated exactly (mode "exact").
"""

from __future__ import annotations

from ..model import Biped
from ..problem import ClimbProblem
from .base import Formulation
from .free_time import FreeTimePolynomial
from .phase import PhaseFormulation
from .time_polynomial import TimePolynomial

#: zero-dynamics mode -> formulation class
FORMULATIONS: dict[str, type[Formulation]] = {
    "bound": TimePolynomial,
    "collocation": TimePolynomial,
    "exact": PhaseFormulation,
}


def formulation_for(robot: Biped, problem: ClimbProblem) -> Formulation:
    """The formulation of ``problem``'s zero-dynamics mode (with free ends, their variant),
    built for ``robot``."""
    if problem.free and problem.zero_dynamics != "exact":
        return FreeTimePolynomial(robot, problem)
    return FORMULATIONS[problem.zero_dynamics](robot, problem)


__all__ = [
    "FORMULATIONS",
    "Formulation",
    "FreeTimePolynomial",
    "PhaseFormulation",
    "TimePolynomial",
    "formulation_for",
]
