"""The paper's closed forms: Eq. (21), its particular part, and the Moore-Penrose variants.

Naming (paper notes): the paper calls ``J+ Xd_n`` the "homogeneous solution"; in standard terms it is
the *particular* (weighted minimum-norm) solution, and ``(I - J+ J_n) z`` is the *homogeneous*
(null-space) part. The code uses the standard words.

With ``W = Sigma1^`` (positive definite) and ``J = J_n``:

* weighted pseudo-inverse   ``J+ = W^-1 J' (J W^-1 J')^-1``                        (Eq. (21))
* closed form, Fig. 2:      ``qd = J+ Xd_n + (I - J+ J) W^-1 Sigma2^``              (Eq. (21))
  (the same ``qd`` with ``Sigma2`` or ``Sigma2^``, because ``(I - J+ J) W^-1 J' = 0``; it is exactly
  the KKT solution of the equality-constrained QP)
* particular part, Fig. 3:  ``qd = J+ Xd_n``
* Moore-Penrose, Fig. 4:    ``qd = J* Xd_n + (I - J* J) W^-1 Sigma2``, ``J* = J' (J J')^-1``
  (``Sigma2`` of the reference terms only, Hessian with the ``k_n`` term, as in Fig. 4's caption)
* Moore-Penrose particular, Fig. 5: ``qd = J* Xd_n``

Every inverse is a Cholesky factorisation and triangular solves; a matrix that is not numerically
positive definite raises :class:`NotPositiveDefinite` (status ``singular``), never garbage.
"""

from __future__ import annotations

from .arrays import FloatArray
from .formulation import QuadraticProgram
from .kkt import Cholesky, NotPositiveDefinite, TaskOptimum, task_optimum, unseen_columns

__all__ = ["Cholesky", "NotPositiveDefinite", "TaskOptimum", "moore_penrose",
           "moore_penrose_particular", "task_optimum", "unseen_columns", "weighted_closed_form",
           "weighted_particular"]

def _hessian(qp: QuadraticProgram) -> Cholesky:
    name = "Sigma1^ (the Hessian of cost (3) with the k_n term)"
    try:
        return Cholesky.of(qp.P, name)
    except NotPositiveDefinite as exc:
        unseen = unseen_columns(qp.P)
        if not unseen:
            raise
        raise NotPositiveDefinite(
            f"{exc}: no control point and not the end-effector task moves joint index(es) "
            f"{', '.join(map(str, unseen))} (0-based; their Jacobian columns are zero): add a "
            f"control point off their axes (a tool tip or finger frame)") from None


def weighted_particular(qp: QuadraticProgram) -> FloatArray:
    """``J+ Xd_n`` with ``J+ = W^-1 J' (J W^-1 J')^-1``, ``W = Sigma1^`` (Fig. 3)."""
    return task_optimum(qp.P, qp.q, qp.A, qp.b, factor=_hessian(qp), certify=False).direction


def weighted_closed_form(qp: QuadraticProgram) -> FloatArray:
    """Eq. (21): ``qd = J+ Xd_n + (I - J+ J_n) W^-1 Sigma2^`` (Fig. 2).

    Written as ``g + J+ (Xd_n - J g)`` with ``g = W^-1 Sigma2^``, which is the same expression
    with one solve less (:func:`task_optimum`).
    """
    return task_optimum(qp.P, qp.q, qp.A, qp.b, factor=_hessian(qp), certify=False).qdot


def moore_penrose_particular(qp: QuadraticProgram) -> FloatArray:
    """``J* Xd_n`` with ``J* = J' (J J')^-1`` (Fig. 5)."""
    gram = Cholesky.of(qp.A @ qp.A.T, "J_n J_n' (J_n must have full row rank)")
    return qp.A.T @ gram.solve(qp.b)


def moore_penrose(qp: QuadraticProgram) -> FloatArray:
    """``J* Xd_n + (I - J* J_n) Sigma1^-1 Sigma2`` (Fig. 4; ``Sigma2`` of the reference terms only).

    Written as ``g + J* (Xd_n - J g)`` with ``g = Sigma1^-1 Sigma2``.
    """
    gram = Cholesky.of(qp.A @ qp.A.T, "J_n J_n' (J_n must have full row rank)")
    gradient = _hessian(qp).solve(qp.sigma2)
    return gradient + qp.A.T @ gram.solve(qp.b - qp.A @ gradient)
