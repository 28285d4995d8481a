"""The small base class of the objective's terms, and the part of the objective each gives.

A :class:`CostTerm` (Pink's ``Task.compute_qp_objective``) gives its part of
``1/2 qd' P qd + q' qd`` at a :class:`~qpredund.state.StepState` (:meth:`CostTerm.objective`); the
formulation sums the parts (:func:`qpredund.formulation.formulate`). A term that is a task (the
end-effector velocity, Eq. (7)) also gives the equality ``A qd = b``
(:meth:`CostTerm.equality`); a regularisation changes the summed Hessian instead
(:meth:`CostTerm.regularisation`).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..arrays import FloatArray

if TYPE_CHECKING:
    from ..state import StepState


@dataclass(frozen=True)
class Objective:
    """``1/2 qd' hessian qd + linear' qd``: one term's part of the objective.

    ``rows`` (optional): the term's stacked least-squares rows ``(J, Xd, k per row)`` when the part is
    ``sum_rows k |Xd - J qd|^2`` of cost (3) (``hessian = 2 J' diag(k) J``, ``linear = -2 J' diag(k)
    Xd``), so that cost (3) and the Moore-Penrose variants can be evaluated; ``None`` for a part
    that is not a reference term (the end-effector term of Eq. (12)).
    """

    hessian: FloatArray
    linear: FloatArray
    rows: tuple[FloatArray, FloatArray, FloatArray] | None = None


class CostTerm(abc.ABC):
    """One term of the objective (module docstring)."""

    @abc.abstractmethod
    def objective(self, state: StepState) -> Objective | None:
        """This term's part at ``state``; ``None``: it adds nothing to the sum."""

    def equality(self, state: StepState) -> tuple[FloatArray, FloatArray] | None:
        """``(A, b)`` of the equality ``A qd = b`` this term imposes; ``None`` for a soft term."""
        return None

    def regularisation(self) -> float | None:
        """The eigenvalue floor (fraction of the largest eigenvalue) this term applies to the
        summed Hessian; ``None`` for a term that is not a regularisation."""
        return None
