"""The posture term of cost (3): ``k_p |g (q_nominal - q) - I qd|^2`` (:mod:`qpredund.posture`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..posture import Posture
from .base import CostTerm

if TYPE_CHECKING:
    from ..problem import Term
    from ..state import StepState


@dataclass(frozen=True)
class PostureTerm(CostTerm):
    """One row block ``k_p |g (q_nominal - q) - I qd|^2`` (rad/s) at the state's ``q``."""

    posture: Posture

    def terms(self, state: StepState) -> tuple[Term, ...]:
        return (self.posture.term(state.q),)
