"""The regularisation: an eigenvalue floor on ``Sigma1^`` for unique, minimum-norm answers.

Where ``Sigma1^`` is singular (a joint that moves no control point, ``k_n = 0``), cost (3) is flat
along its null space ``N`` and has many optima. Lifting the eigenvalues below ``floor`` times the
largest to that floor adds ``floor/2 |P_N qd|^2``: the answer is the optimum with no component in
``N`` (the minimum-norm optimum) whatever the solver or its warm start. Where no eigenvalue is below
the floor the Hessian is returned as it is (no bias). Applied by the controller's QP
(:func:`qpredund.formulation.scaled_task_program`); the closed forms keep reporting ``singular``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..arrays import FloatArray
from ..kkt import EIGENVALUE_FLOOR, floored_hessian
from .base import CostTerm

if TYPE_CHECKING:
    pass

@dataclass(frozen=True)
class EigenvalueFloor(CostTerm):
    """Lift the Hessian's eigenvalues below ``fraction`` of the largest (module docstring)."""

    fraction: float = EIGENVALUE_FLOOR

    def __post_init__(self) -> None:
        fraction = float(self.fraction)
        if not (np.isfinite(fraction) and 0.0 <= fraction < 1.0):
            from ..errors import InvalidProblem
            raise InvalidProblem(f"eigenvalue_floor: must be in [0, 1), got {self.fraction!r}")
        object.__setattr__(self, "fraction", fraction)

    def regularisation(self) -> float:
        return self.fraction

    def lift(self, hessian: FloatArray) -> FloatArray:
        """The part this term adds to ``hessian``: ``floored - hessian`` (zero when none is lifted)."""
        return floored_hessian(hessian, self.fraction) - hessian
