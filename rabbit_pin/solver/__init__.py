"""Solving a :class:`~rabbit_pin.problem.ClimbProblem`: one package, one entry, :func:`solve`.

Inside, in the order one solve runs them:

* :mod:`.driver`: :func:`solve`, the strategy (module docstring there), the Solution it returns;
* :mod:`.starts`: the starting points, the multi-start and its local SLSQP solve;
* :mod:`.rounds`: optimizer runs on a growing grid, and trust-constr's certificate;
* :mod:`.adapters`: one optimizer run of a round for each solver (:data:`SOLVERS`);
* :mod:`.dense`: the dense-grid check and where the grid gains points.

The rest of the package sees only what this module exports.
"""

from __future__ import annotations

from .adapters import SOLVERS
from .driver import DERIVATIVES, solve
from .starts import DEFAULT_STARTS

__all__ = ["DEFAULT_STARTS", "DERIVATIVES", "SOLVERS", "solve"]
