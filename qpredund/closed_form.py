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

from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError
from scipy.linalg.lapack import dpotrf, dpotrs

from .formulation import QuadraticProgram
from .problem import FloatArray

#: Smallest accepted ratio of the smallest to the largest squared Cholesky pivot (a cheap lower
#: bound on 1/cond); below it the matrix is treated as singular.
PIVOT_RATIO_TOLERANCE = 1e-13


class NotPositiveDefinite(LinAlgError):
    """A matrix that must be positive definite is not (numerically); the message names it."""


@dataclass(frozen=True)
class Cholesky:
    """Upper Cholesky factor ``U`` of a symmetric positive-definite ``M = U'U``.

    LAPACK ``dpotrf``/``dpotrs`` are called directly: this runs once or twice per control step, and
    ``scipy.linalg.cholesky``'s argument checks cost more than the factorisation of a 7 x 7 matrix.
    """

    factor: FloatArray

    @classmethod
    def of(cls, matrix: FloatArray, name: str) -> Cholesky:
        if matrix.shape[0] == 0:
            return cls(np.zeros((0, 0)))
        factor, info = dpotrf(matrix, lower=0, clean=1)
        if info != 0:
            raise NotPositiveDefinite(f"{name} is not positive definite")
        pivots = factor.diagonal()  # positive: dpotrf succeeded
        smallest, largest = pivots.min(), pivots.max()
        if not np.isfinite(largest) or smallest * smallest < PIVOT_RATIO_TOLERANCE * largest * largest:
            raise NotPositiveDefinite(
                f"{name} is numerically singular (pivot ratio {smallest / largest:.3g})")
        return cls(factor)

    def solve(self, rhs: FloatArray) -> FloatArray:
        """``M^-1 rhs`` by two triangular solves (``rhs`` a vector or a matrix of columns)."""
        if self.factor.shape[0] == 0:
            return np.zeros_like(rhs)
        solution, info = dpotrs(self.factor, rhs, lower=0)
        if info != 0:  # pragma: no cover - dpotrs fails only on malformed arguments
            raise LinAlgError(f"dpotrs failed with info = {info}")
        return solution


#: A diagonal entry of ``Sigma1^`` below this fraction of its largest is a joint no term moves.
UNSEEN_DIAGONAL_TOLERANCE = 1e-20


def unseen_columns(hessian: FloatArray) -> tuple[int, ...]:
    """Joint indices ``j`` with ``Sigma1^_jj = sum 2 k_i |J_i[:, j]|^2 + 2 k_n |J_n[:, j]|^2 = 0``:
    the column of ``j`` is zero in every weighted Jacobian, so ``Sigma1^`` is singular."""
    diagonal = np.diagonal(hessian)
    if diagonal.size == 0:
        return ()
    return tuple(int(j) for j in np.flatnonzero(
        diagonal <= UNSEEN_DIAGONAL_TOLERANCE * max(float(diagonal.max()), 0.0)))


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


def _weighted_task(qp: QuadraticProgram) -> tuple[Cholesky, FloatArray, Cholesky]:
    """Factors shared by Eq. (21) and its particular part: ``W``, ``W^-1 J'`` and ``J W^-1 J'``."""
    w = _hessian(qp)
    w_inv_jt = w.solve(qp.A.T)
    task = Cholesky.of(qp.A @ w_inv_jt, "J_n W^-1 J_n' (J_n must have full row rank)")
    return w, w_inv_jt, task


def weighted_particular(qp: QuadraticProgram) -> FloatArray:
    """``J+ Xd_n`` with ``J+ = W^-1 J' (J W^-1 J')^-1``, ``W = Sigma1^`` (Fig. 3)."""
    _, w_inv_jt, task = _weighted_task(qp)
    return w_inv_jt @ task.solve(qp.b)


def weighted_closed_form(qp: QuadraticProgram) -> FloatArray:
    """Eq. (21): ``qd = J+ Xd_n + (I - J+ J_n) W^-1 Sigma2^`` (Fig. 2).

    Written as ``g + W^-1 J' (J W^-1 J')^-1 (Xd_n - J g)`` with ``g = W^-1 Sigma2^``, which is the
    same expression with one solve less.
    """
    w = _hessian(qp)
    # One solve for [W^-1 Sigma2^ | W^-1 J']: the right-hand sides share the factorisation.
    both = w.solve(np.column_stack([-qp.q, qp.A.T]))
    gradient, w_inv_jt = both[:, 0], both[:, 1:]
    task = Cholesky.of(qp.A @ w_inv_jt, "J_n W^-1 J_n' (J_n must have full row rank)")
    return gradient + w_inv_jt @ task.solve(qp.b - qp.A @ gradient)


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
