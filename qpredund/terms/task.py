"""The end-effector task: the equality ``J_n qd = Xd_n`` and the term of Eq. (12).

The end-effector velocity ``Xd_n`` (m/s, or rad/s rows of a pose task) is the constraint of
Eqs. (7)/(11). The paper adds ``k_n |Xd_n - J_n qd|^2`` to cost (3) (Eq. (12)) to make
``Sigma1^ = Sigma1 + 2 k_n J_n' J_n`` invertible; on ``J_n qd = s Xd_n`` it is a constant plus
``k_n |Xd_n|^2 (1 - s)^2``, so it never changes the constrained optimum. The assembly stacks its
rows after every reference row, with the weight ``k_n`` (:func:`qpredund.formulation.formulate`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray, as_vector, as_weight
from ..errors import InvalidProblem
from .base import CostTerm

if TYPE_CHECKING:
    from ..state import StepState


@dataclass(frozen=True)
class EndEffectorTask(CostTerm):
    """``J_n qd = Xd_n`` with the weight ``k_n`` of Eq. (12) (module docstring).

    Attributes:
        velocity: ``Xd_n`` (ee_task_size,), m/s (rad/s for the angular rows of a pose task).
        weight: ``k_n >= 0``.
    """

    velocity: FloatArray
    weight: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity", as_vector(self.velocity, "ee_velocity"))
        object.__setattr__(self, "weight", as_weight(self.weight, "ee_weight"))

    @classmethod
    def of(cls, velocity: ArrayLike, weight: float = 1.0) -> EndEffectorTask:
        return cls(np.asarray(velocity, dtype=np.float64), weight)

    def equality(self, state: StepState) -> tuple[FloatArray, FloatArray]:
        jacobian = state.ee_jacobian
        if jacobian.shape[0] != self.velocity.size:
            raise InvalidProblem(f"ee_velocity: has {self.velocity.size} values, expected "
                                 f"{jacobian.shape[0]}")
        return jacobian, self.velocity
