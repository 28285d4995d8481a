"""The numeric kernel under both Eq. (21) and the QP: Cholesky factors and the task optimum.

The closed forms (:mod:`qpredund.closed_form`), the formulation (the task penalty's unit,
:func:`~qpredund.formulation.cost_unit`) and the controller (the shortcut) all solve the same
equality-constrained problem ``min 1/2 qd' W qd + c' qd  s.t.  J_n qd = s Xd_n`` with ``W =
Sigma1^`` (Eqs. (15), (21)); this module is that solve, with factorisations and triangular solves
only (no explicit inverse), and the eigenvalue floor of ``Sigma1^``. It imports nothing of qpredund
but the array type, so every layer above may use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import LinAlgError
from scipy.linalg.lapack import dpotrf, dpotrs, dtrtri

from .arrays import FloatArray
from .errors import QpredundError

#: Eigenvalues of ``Sigma1^`` below this fraction of the largest are lifted to it.
EIGENVALUE_FLOOR = 1e-6


def floored_hessian(P: FloatArray, fraction: float = EIGENVALUE_FLOOR) -> FloatArray:
    """``P`` with eigenvalues below ``fraction * lambda_max`` lifted to that floor.

    ``P`` itself (not a reconstruction) when no eigenvalue is below the floor, so well-posed
    problems are solved exactly as posed.
    """
    if P.shape[0] == 0 or fraction <= 0.0:
        return P
    eigenvalues, vectors = np.linalg.eigh(P)
    floor = fraction * max(float(eigenvalues[-1]), 1.0e-12)
    if eigenvalues[0] >= floor:
        return P
    lifted = (vectors * np.maximum(eigenvalues, floor)) @ vectors.T
    lifted += lifted.T
    lifted *= 0.5
    return lifted


#: Smallest accepted ratio of the smallest to the largest squared Cholesky pivot (a cheap lower
#: bound on 1/cond); below it the matrix is treated as singular.
PIVOT_RATIO_TOLERANCE = 1e-13


class NotPositiveDefinite(QpredundError, LinAlgError):
    """A matrix that must be positive definite is not (numerically); the message names it (the
    controller's status ``singular``, never raised to a caller of ``Controller.solve``)."""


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
        return cls(_upper_factor(matrix, name))

    def solve(self, rhs: FloatArray) -> FloatArray:
        """``M^-1 rhs`` by two triangular solves (``rhs`` a vector or a matrix of columns)."""
        if self.factor.shape[0] == 0:
            return np.zeros_like(rhs)
        solution, info = dpotrs(self.factor, rhs, lower=0)
        if info != 0:  # pragma: no cover - dpotrs fails only on malformed arguments
            raise LinAlgError(f"dpotrs failed with info = {info}")
        return solution


def _upper_factor(matrix: FloatArray, name: str) -> FloatArray:
    """``U`` with ``matrix = U'U`` (``matrix`` not empty); raise :class:`NotPositiveDefinite`
    naming it when it is not positive definite or its pivot ratio is below
    :data:`PIVOT_RATIO_TOLERANCE`."""
    factor, info = dpotrf(matrix, lower=0, clean=1)
    if info != 0:
        raise NotPositiveDefinite(f"{name} is not positive definite")
    pivots = factor.diagonal().tolist()  # positive: dpotrf succeeded (a list: few values)
    smallest, largest = min(pivots), max(pivots)
    if not math.isfinite(largest) or smallest * smallest < PIVOT_RATIO_TOLERANCE * largest * largest:
        raise NotPositiveDefinite(
            f"{name} is numerically singular (pivot ratio {smallest / largest:.3g})")
    return factor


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


@dataclass(frozen=True)
class TaskOptimum:
    """The optimum of cost (3) on the task ``J_n qd = s Xd_n`` alone (no bound, no row), Eq. (21).

    Attributes:
        qdot: the optimum at ``s = 1``, Eq. (21) (rad/s).
        direction: ``d qd / d s = J+ Xd_n``, the particular part (Fig. 3): the optimum at scale
            ``s`` is ``qdot - (1 - s) direction``.
        unfloored: certified that every eigenvalue of the Hessian is at least
            ``EIGENVALUE_FLOOR`` times the largest, so :func:`~qpredund.formulation.floored_hessian`
            leaves it as it is (False: not certified, which does not mean floored).
    """

    qdot: FloatArray
    direction: FloatArray
    unfloored: bool


def task_optimum(hessian: FloatArray, linear: FloatArray, A: FloatArray, b: FloatArray,
                 name: str = "Sigma1^", *, factor: Cholesky | None = None,
                 certify: bool = True, floor: float = EIGENVALUE_FLOOR) -> TaskOptimum:
    """:class:`TaskOptimum` of ``min 1/2 qd' W qd + linear' qd  s.t.  A qd = s b``, ``W = hessian``.

    ``g = -W^-1 linear``, ``direction = W^-1 A' (A W^-1 A')^-1 b`` and ``qdot = g + direction -
    W^-1 A' (A W^-1 A')^-1 A g``: one Cholesky factorisation of ``W`` (or ``factor``, given) and
    one of ``A W^-1 A'``, triangular solves only. ``certify``: also compute ``unfloored``
    (:func:`_unfloored` for the eigenvalue floor ``floor``, a fraction of the largest: the
    inverse of the triangular factor, for its norm only); False leaves it False.

    Raises:
        NotPositiveDefinite: ``W`` or ``A W^-1 A'`` (``A`` without full row rank).
    """
    # LAPACK directly (no wrapper objects): this runs every control step on 7 x 7 matrices
    upper = _upper_factor(hessian, name) if factor is None else factor.factor
    gradient, _ = dpotrs(upper, linear, lower=0)
    gradient *= -1.0
    w_inv_jt, _ = dpotrs(upper, A.T, lower=0)
    task = _upper_factor(A @ w_inv_jt, "J_n W^-1 J_n' (J_n must have full row rank)")
    both = np.empty((A.shape[0], 2))
    both[:, 0] = b
    both[:, 1] = A @ gradient
    solved, _ = dpotrs(task, both, lower=0)
    t = w_inv_jt @ solved
    direction = t[:, 0]
    qdot = gradient + direction
    qdot -= t[:, 1]
    return TaskOptimum(qdot, direction, certify and _unfloored(hessian, upper, floor))


def _unfloored(hessian: FloatArray, upper: FloatArray, floor: float = EIGENVALUE_FLOOR) -> bool:
    """``|W|_F |U^-1|_F^2 <= 1 / floor`` (``W = U'U``) and ``|W|_F >= 1e-12`` (True for no floor).

    ``lambda_max <= |W|_F`` and ``1 / lambda_min = |W^-1|_2 <= trace(W^-1) = |U^-1|_F^2``, so the
    first implies ``lambda_min >= floor lambda_max``; with the second (``lambda_max >=
    |W|_F / sqrt(n) >= 1e-12`` for the floor's own lower limit, up to ``sqrt(n)``) it certifies
    that :func:`~qpredund.formulation.floored_hessian` returns ``W`` as it is. It overestimates
    the condition number by at most ``n^1.5``: False is not a verdict (the caller asks
    ``floored_hessian``)."""
    if floor <= 0.0:
        return True
    inverse_factor, info = dtrtri(upper, lower=0)
    if info != 0:  # pragma: no cover - a factor with positive pivots is invertible
        return False
    flat_w, flat_inverse = hessian.ravel(), inverse_factor.ravel()
    w_norm = math.sqrt(float(np.dot(flat_w, flat_w)))
    return (w_norm * float(np.dot(flat_inverse, flat_inverse)) * floor <= 1.0
            and w_norm >= math.sqrt(hessian.shape[0]) * 1e-12)
