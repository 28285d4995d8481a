"""Reference terms computed from the obstacles at each step: the reference law of cost (3).

:class:`LawReferences`: ``Xd_i`` of the control points from :class:`~qpredund.references.
ReferenceLaw` at the step's ``q`` and obstacles ("a safe direction and a limited speed", m/s),
one row ``k_i |Xd_i - J_i qd|^2`` per point (Eq. (3)). :class:`LinkReferences`: the same law at the
point of every moving link segment closest to its nearest obstacle, terms ``link:<segment>``
(:func:`~qpredund.references.link_references`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING

from ..arrays import FloatArray, as_weight
from ..problem import Term
from ..references import ReferenceLaw, link_references
from .base import CostTerm

if TYPE_CHECKING:
    from ..state import StepState


@dataclass(frozen=True)
class LawReferences(CostTerm):
    """``sum_i k_i |Xd_i - J_i qd|^2`` with ``Xd_i`` from ``law`` at the state (module docstring).

    Attributes:
        law: the reference law.
        points: the control points that carry a term, in order.
        weights: control point -> ``k_i >= 0``; 1.0 for a point missing here.
    """

    law: ReferenceLaw
    points: tuple[str, ...]
    weights: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", tuple(self.points))
        object.__setattr__(self, "weights", MappingProxyType(
            {point: as_weight(weight, f"weights[{point!r}]")
             for point, weight in self.weights.items()}))

    def velocities(self, state: StepState) -> dict[str, FloatArray]:
        """``Xd_i`` (m/s) of :attr:`points` at ``state``."""
        computed = self.law(state.robot, state.q, state.obstacles)
        return {point: computed[point] for point in self.points}

    def terms(self, state: StepState) -> tuple[Term, ...]:
        if not self.points:
            return ()
        computed = self.velocities(state)
        jacobians = state.point_jacobians
        return tuple(Term(jacobian=jacobians[point], velocity=computed[point],
                          weight=self.weights.get(point, 1.0), point=point)
                     for point in self.points)


@dataclass(frozen=True)
class LinkReferences(CostTerm):
    """The law at the closest point of every moving link segment, weight ``k_s`` (module docstring).

    Attributes:
        law: the reference law.
        link_radius: the segments' capsule radius, m.
        weight: ``k_s >= 0`` of every link term.
    """

    law: ReferenceLaw
    link_radius: float = 0.0
    weight: float = 1.0

    def terms(self, state: StepState) -> tuple[Term, ...]:
        return tuple(Term(jacobian=r.jacobian, velocity=r.velocity, weight=self.weight,
                          point=r.name)
                     for r in link_references(self.law, state.robot, state.q, state.obstacles,
                                              self.link_radius))
