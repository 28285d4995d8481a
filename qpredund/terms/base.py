"""The small base class of the objective's terms: each gives rows of cost (3), the assembly sums them.

A :class:`CostTerm` (Pink's ``Task``) gives, at a :class:`~qpredund.state.StepState`, the rows
``k_i |Xd_i - J_i qd|^2`` it adds to cost (3) (:meth:`CostTerm.terms`, each row a
:class:`~qpredund.problem.Term`: ``J_i`` in m/rad or rad/rad, ``Xd_i`` in m/s or rad/s, ``k_i >=
0``). The one assembly (:func:`qpredund.formulation.formulate`) stacks every term's rows and forms
``Sigma1^ = sum 2 k_i J_i' J_i`` and ``Sigma2^ = sum 2 k_i J_i' Xd_i`` (Eqs. (9), (15)) in two
products. The task (the end-effector velocity, Eq. (7)) gives the equality ``J_n qd = Xd_n``
instead (:meth:`CostTerm.equality`), with its weight ``k_n`` of Eq. (12); a regularisation changes
the summed Hessian (:meth:`CostTerm.regularisation`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..arrays import FloatArray

if TYPE_CHECKING:
    from ..problem import Term
    from ..state import StepState


class CostTerm:
    """One term of the objective (module docstring)."""

    def terms(self, state: StepState) -> tuple[Term, ...]:
        """The rows ``k_i |Xd_i - J_i qd|^2`` this term adds to cost (3) at ``state`` (none by
        default: a task or a regularisation)."""
        return ()

    def equality(self, state: StepState) -> tuple[FloatArray, FloatArray] | None:
        """``(A, b)`` of the equality ``A qd = b`` this term imposes; ``None`` for a soft term."""
        return None

    def regularisation(self) -> float | None:
        """The eigenvalue floor (fraction of the largest eigenvalue) this term applies to the
        summed Hessian; ``None`` for a term that is not a regularisation."""
        return None
