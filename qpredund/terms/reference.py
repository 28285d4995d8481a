"""The reference term of cost (3): each control point's velocity against its reference.

For control points ``i = 1 .. n-1`` with Jacobians ``J_i`` (m/rad), reference velocities ``Xd_i``
(m/s) and weights ``k_i >= 0``::

    sum_i k_i |Xd_i - J_i qd|^2 = 1/2 qd' Sigma1 qd - Sigma2' qd + const                 (3), (9)

    Sigma1 = sum_i 2 k_i J_i' J_i,     Sigma2 = sum_i 2 k_i J_i' Xd_i

Each term gives its rows; the one assembly (:func:`qpredund.formulation.formulate`) forms
``Sigma1``, ``Sigma2`` from every term's rows stacked (:func:`stacked_rows`), as it does for the
raw-mode :class:`~qpredund.Problem`, whose Jacobians come in the request.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray, as_weight
from ..errors import InvalidProblem
from ..problem import Term
from .base import CostTerm

if TYPE_CHECKING:
    from ..state import StepState


@dataclass(frozen=True)
class ReferenceTerm(CostTerm):
    """``sum_i k_i |Xd_i - J_i qd|^2`` over the control points of ``references`` (module docstring).

    Attributes:
        references: control point -> ``Xd_i`` (workspace_dim,), m/s, in the mapping's order.
        weights: control point -> ``k_i >= 0``; 1.0 for a point missing here.
    """

    references: Mapping[str, FloatArray]
    weights: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "references", MappingProxyType(dict(self.references)))
        object.__setattr__(self, "weights", MappingProxyType(
            {point: as_weight(weight, f"weights[{point!r}]")
             for point, weight in self.weights.items()}))

    def terms(self, state: StepState) -> tuple[Term, ...]:
        """The :class:`~qpredund.problem.Term` of every reference at ``state`` (validated against
        the robot: known points, none on the end-effector)."""
        from ..robots.base import is_ee_name  # the robots load Pinocchio: when used

        robot = state.robot
        known = set(robot.control_points)
        for point in self.references:
            if is_ee_name(robot, point) or point == robot.ee_point:
                raise InvalidProblem(
                    f"references: {point!r} is the end-effector, whose velocity is the "
                    f"constraint (give it as ee_velocity)")
        for mapping_name, mapping in (("references", self.references),
                                      ("weights", self.weights)):
            for point in mapping:
                if point not in known and not is_ee_name(robot, point):
                    raise InvalidProblem(
                        f"{mapping_name}: unknown control point {point!r} of robot "
                        f"{robot.name!r} (known: {', '.join(robot.control_points)})")
        jacobians = state.point_jacobians if self.references else {}
        return tuple(Term(jacobian=jacobians[point], velocity=velocity,
                          weight=self.weights.get(point, 1.0), point=point)
                     for point, velocity in self.references.items())



def stacked_rows(terms: Sequence[Term], dof: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(J, Xd, k per row)`` of ``terms`` stacked in order (as :class:`~qpredund.Problem` does)."""
    if not terms:
        return np.zeros((0, dof)), np.zeros(0), np.zeros(0)
    jacobian = np.concatenate([t.jacobian for t in terms])
    velocity = np.concatenate([t.velocity for t in terms])
    weights: list[float] = []
    for t in terms:
        weights += [t.weight] * t.jacobian.shape[0]
    return jacobian, velocity, np.array(weights)


@dataclass(frozen=True)
class GivenReferences(CostTerm):
    """Reference terms whose Jacobians are given (:class:`~qpredund.problem.Term`: a raw-mode
    request's, the link references along the links, a posture term), not read from the robot."""

    given: tuple[Term, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "given", tuple(self.given))

    def terms(self, state: StepState) -> tuple[Term, ...]:
        return self.given


def reference_term(references: Mapping[str, ArrayLike],
                   weights: Mapping[str, float] | None = None) -> ReferenceTerm:
    """:class:`ReferenceTerm` from plain values (velocities as any array-like)."""
    return ReferenceTerm({point: np.asarray(v, dtype=np.float64)
                          for point, v in references.items()}, dict(weights or {}))
