"""Cost (3) as a quadratic program: the one formulation used by every QP solver.

Expanding cost (3) with the term the paper adds in Eq. (12) (zero on the feasible set)::

    G^(qd) = sum_{i<n} k_i |Xd_i - J_i qd|^2 + k_n |Xd_n - J_n qd|^2
           = 1/2 qd' Sigma1^ qd - Sigma2^' qd + const

with, as in Eqs. (9) and (15),

    Sigma1  = sum_{i<n} 2 k_i J_i' J_i        Sigma1^ = Sigma1 + 2 k_n J_n' J_n
    Sigma2  = sum_{i<n} 2 k_i J_i' Xd_i       Sigma2^ = Sigma2 + 2 k_n J_n' Xd_n

so the QP handed to a solver is::

    minimise    1/2 x' P x + q' x      P = Sigma1^,  q = -Sigma2^
    subject to  A x = b                A = J_n,      b = Xd_n            (7)
                lb <= x <= ub          joint-velocity bounds, rad/s
                G x <= h               extra rows (collision, position, acceleration limits)

The ``k_n`` term only makes ``P`` positive definite (when the stacked Jacobians have full column rank);
on ``J_n x = b`` it is a constant, so it never changes the minimiser (paper notes).

**The QP the controller solves** (:func:`scaled_task_program`) makes the task scale a variable, so
that it is feasible whenever rest is. With ``x = (qd, s)`` (and ``sigma`` when acceleration rows
exist)::

    minimise    1/2 qd' Sigma1~ qd - Sigma2^' qd + w (1 - s)^2 + w1 (1 - s) [+ W sigma^2 + W1 sigma]
    subject to  J_n qd - s Xd_n = 0,   0 <= s <= 1,   lb <= qd <= ub
                G qd - r sigma <= h  (G_k qd <= s h_k where h_k < 0),   sigma >= 0

* ``Sigma1~`` is ``Sigma1^`` with its eigenvalues below ``EIGENVALUE_FLOOR`` times the largest lifted
  to that floor. Where ``Sigma1^`` is singular (a joint that moves no control point, ``k_n = 0``),
  cost (3) is flat along its null space ``N`` (a subspace of ``null(J_n)``, so the feasible set is
  invariant along it) and the floor adds ``floor/2 |P_N qd|^2``: the answer is the optimum with no
  component in ``N``, the minimum-norm optimum, whatever the solver or its warm start. Where no
  eigenvalue is below the floor, ``Sigma1~ = Sigma1^`` exactly (no bias).
* ``w (1 - s)^2 + w1 (1 - s)``: the penalty that drives ``s`` to 1. The minimum cost (3) at scale
  ``s``, ``c(s)``, is convex, so the penalised optimum is the lexicographic one ("the largest
  feasible ``s``, then the least cost (3)") as soon as ``w1`` exceeds ``c'(s*)``: the linear part is
  an exact penalty, the quadratic part keeps the Hessian positive definite. ``w``, ``w1`` are
  :data:`TASK_WEIGHT` times :func:`cost_unit` (the scale of ``Sigma1^`` and of the velocities, so
  the penalty follows the user's choice of ``k_i``); larger weights only worsen the conditioning.
  On ``J_n qd = s Xd_n`` the ``k_n`` term of ``Sigma1^`` adds ``k_n |Xd_n|^2 (1 - s)^2``: one more
  push towards ``s = 1``, nothing else.
* A hard row that rest violates (``h_k < 0``: a damper whose clearance is already below ``d_s``
  demands separation at ``-h_k`` m/s, a position row demands a return into the limits) reads
  ``G_k qd <= s h_k``: the demanded motion is part of the task and scales with it, so ``s = 0``,
  ``qd = 0`` stays feasible and the row still forbids any approach (``n' J_p qd >= 0`` at
  ``s = 0``). At ``s = 1`` it is the row as given, and the feasible ``s`` of the rows as given
  stay feasible, so only steps that rest alone could not answer change (:func:`demanding_rows`).
* A row in the task's row space, ``G_k = alpha' J_n`` (the blocked-task rows of
  :mod:`~qpredund.limits.blocked_task`, or a user's), is under ``J_n qd = s Xd_n`` the bound
  ``s (alpha' Xd_n) <= h_k`` on the task scale, and is posed as the row ``s <= h_k / alpha' Xd_n``
  (:func:`task_space_rows`): on ``qd`` it would be linearly dependent on the equality rows, a
  degenerate active set whenever it binds (ProxQP failed on most steps of a stuck UR5 with it).
* ``sigma >= 0`` (acceleration rows only, ``r_k = qddot_max_j dt`` on them, 0 elsewhere) widens the
  acceleration interval by ``sigma qddot_max dt``. Its linear weight ``W1`` is
  :data:`RELAXATION_WEIGHT` times the task penalty's largest slope ``2 w + w1``, so a unit of
  ``sigma`` costs more than any gain in ``s`` it could buy unless ``ds/dsigma`` exceeds
  :data:`RELAXATION_WEIGHT` (doubling the acceleration interval would have to more than double
  the task speed): ``sigma`` stays 0 while rest is feasible within the acceleration limits, and is
  the least widening that makes rest feasible otherwise. With it the QP is
  feasible whenever the hard rows (dampers, impact rows, the position/velocity box) admit rest:
  no second solve, and no infeasibility test by the solver, on the hot path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg

from .arrays import FloatArray
from .kkt import EIGENVALUE_FLOOR, TaskOptimum, floored_hessian, task_optimum
from .lazy import derived, materialised
from .problem import Problem
from .qp import DenseQP

if TYPE_CHECKING:
    from .step import Step

#: ``w`` and ``w1`` of the task-scale penalty ``w (1 - s)^2 + w1 (1 - s)``, in units of
#: :func:`cost_unit`.
TASK_WEIGHT = 1e4
TASK_LINEAR_WEIGHT = 1e4
#: ``W1`` of the acceleration relaxation, as a multiple of ``2 w + w1`` (the task penalty's slope
#: at ``s = 0``); ``W = w``. Heavier weights (10, 100, 1e3) were measured to stall ProxQP for
#: 1e3-1e5 iterations on the harvest steps that need the relaxation (DAQP: same answer).
RELAXATION_WEIGHT = 1.0


@dataclass(frozen=True)
class QuadraticProgram(DenseQP):
    """Cost (3) as a :class:`DenseQP` in ``qd`` with the fixed task ``J_n qd = Xd_n``.

    Also keeps ``sigma1`` and ``sigma2`` (reference terms only, Eq. (9)) because the Moore-Penrose
    variants of Figs. 4-5 use them (:func:`formulate` of a problem computes them on first read:
    :mod:`qpredund.lazy`), and the stacked reference terms (``reference_jacobian``,
    ``reference_velocity``, ``reference_weight`` per row) to evaluate cost (3).
    """

    if TYPE_CHECKING:   # required fields (what mypy's dataclass plugin is told)
        sigma1: FloatArray
        sigma2: FloatArray
    else:               # descriptors (qpredund.lazy): formulate(problem) derives them when read
        sigma1: FloatArray = derived()
        sigma2: FloatArray = derived()
    reference_jacobian: FloatArray
    reference_velocity: FloatArray
    reference_weight: FloatArray
    #: ``r`` (n_in,): how far each row widens per unit of the acceleration relaxation ``sigma``
    #: (``qddot_max_j dt`` on acceleration rows, 0 on hard rows); ``None``: every row is hard.
    relaxation: FloatArray | None = None
    #: ``k_n`` of the end-effector term.
    ee_weight: float = 1.0
    #: One name per row of ``G`` (empty: unnamed), reported when the row is active.
    labels: tuple[str, ...] = ()
    #: The eigenvalue floor :func:`scaled_task_program` applies to ``P``
    #: (:mod:`qpredund.terms.regularisation`; 0: none).
    eigenvalue_floor: float = EIGENVALUE_FLOOR

    def __getstate__(self) -> dict[str, Any]:
        return materialised(self)

    def reference_cost(self, x: FloatArray) -> float:
        """Cost (3) at ``x``: ``sum_i k_i |Xd_i - J_i x|^2`` over the reference terms."""
        residual = self.reference_velocity - self.reference_jacobian @ x
        return float(self.reference_weight @ (residual * residual))

    def describe(self) -> str:
        """A printable summary of the matrices (for debugging and ``QuadraticProgram`` inspection)."""
        with np.printoptions(precision=6, suppress=True, linewidth=120):
            parts = [f"QP: n={self.n} n_eq={self.n_eq} n_in={self.n_in}",
                     f"P = Sigma1^ =\n{self.P}", f"q = -Sigma2^ = {self.q}",
                     f"A = J_n =\n{self.A}", f"b = Xd_n = {self.b}",
                     f"lb = {self.lb}", f"ub = {self.ub}"]
            if self.n_in:
                parts += [f"G =\n{self.G}", f"h = {self.h}"]
        return "\n".join(parts)


def formulate(source: Problem | Step) -> QuadraticProgram:
    """The QP of cost (3) (Eqs. (9), (12)-(15)); see the module docstring.

    ``formulate(problem)``: a :class:`~qpredund.Problem` that carries its Jacobians, bounds and
    rows (raw mode). ``formulate(step)``: a :class:`~qpredund.step.Step`, the rows of its terms
    (:mod:`qpredund.terms`) and its task at its state, and the bounds and rows of its limits
    (:mod:`qpredund.limits`, in row order). Both go through the one assembly
    (:func:`_program`), so ``formulate(step)`` and ``formulate(Problem.from_step(step))`` are
    the same QP, bit for bit.
    """
    if isinstance(source, Problem):
        problem = source
        if problem.inequality_matrix is None or problem.inequality_bound is None:
            G, h = np.zeros((0, problem.dof)), np.zeros(0)
        else:
            G, h = problem.inequality_matrix, problem.inequality_bound
        return _program(problem.reference_jacobian, problem.reference_velocity,
                        problem.reference_weight, problem.ee_jacobian, problem.ee_velocity,
                        problem.ee_weight, problem.lower_bounds(), problem.upper_bounds(), G, h,
                        problem.inequality_labels, problem.inequality_relaxation,
                        EIGENVALUE_FLOOR)
    step = source
    jacobian, velocity, weight = step.reference_rows
    A, b = step.equality
    lower, upper, rows = step.limit_rows
    return _program(jacobian, velocity, weight, A, b, step.ee_weight, lower, upper, rows.matrix,
                    rows.bound, rows.labels, rows.relaxation, step.eigenvalue_floor)


def _program(reference_jacobian: FloatArray, reference_velocity: FloatArray,
             reference_weight: FloatArray, A: FloatArray, b: FloatArray, ee_weight: float,
             lower: FloatArray, upper: FloatArray, G: FloatArray, h: FloatArray,
             labels: tuple[str, ...], relaxation: FloatArray | None,
             eigenvalue_floor: float) -> QuadraticProgram:
    """The one assembly of cost (3): the stacked rows in two products.

    With every reference row and the task's rows stacked, ``M = [J_1; ..; J_n]``, ``v = [Xd_1;
    ..; Xd_n]`` and ``w`` the row weights ``2 k_i`` (``2 k_n`` on the task's rows): ``Sigma1^ =
    (M' diag(w)) M`` (symmetrised) and ``Sigma2^ = (M' diag(w)) v``. ``sigma1`` / ``sigma2`` (the
    reference rows alone: the Moore-Penrose variants) are computed when first read. (Products
    of ``diag(sqrt(w)) M`` with itself would be exactly symmetric without the symmetrisation, but
    the square roots' rounding moved ``Sigma1^`` by an ulp, enough to push OSQP past its
    iteration limit on the paper's planar example with tight bounds: tests/test_core.py.)
    """
    references = reference_jacobian.shape[0]
    weight = np.empty(references + A.shape[0])
    weight[:references] = reference_weight
    weight[references:] = ee_weight
    weight *= 2.0
    rows = np.concatenate((reference_jacobian, A))
    velocity = np.concatenate((reference_velocity, b))
    weighted = rows.T * weight              # sum_i 2 k_i J_i' as one block
    hessian = weighted @ rows
    # Symmetrise: the product is symmetric only up to rounding, and ProxQP reads the whole matrix.
    hessian += hessian.T
    hessian *= 0.5
    linear = weighted @ velocity
    linear *= -1.0
    if relaxation is not None and not np.any(relaxation > 0.0):
        relaxation = None
    qp = QuadraticProgram.__new__(QuadraticProgram)
    qp.__dict__.update(
        P=hessian, q=linear, A=A, b=b, lb=lower, ub=upper, G=G, h=h,
        reference_jacobian=reference_jacobian, reference_velocity=reference_velocity,
        reference_weight=reference_weight, relaxation=relaxation, ee_weight=ee_weight,
        labels=labels, eigenvalue_floor=eigenvalue_floor,
        _derivation=partial(_reference_sigmas, weighted[:, :references], reference_jacobian,
                            reference_velocity))
    return qp


def _reference_sigmas(weighted: FloatArray, jacobian: FloatArray,
                      velocity: FloatArray) -> dict[str, FloatArray]:
    """``sigma1 = sum_i 2 k_i J_i' J_i`` and ``sigma2 = sum_i 2 k_i J_i' Xd_i`` of the reference
    rows (``weighted``: their block of :func:`_program`'s ``M' diag(w)``)."""
    return {"sigma1": weighted @ jacobian, "sigma2": weighted @ velocity}


def cost_unit(qp: QuadraticProgram, hessian: FloatArray | None = None,
              optimum: TaskOptimum | None = None) -> float:
    """The unit the task penalty's weights are counted in (dimension of cost (3)).

    The larger of 1, cost (3) at rest with the ``k_n`` term (``sum_i k_i |Xd_i|^2 + k_n |Xd_n|^2``)
    and ``|dc/ds|`` at ``s = 1`` of the equality-constrained problem (no bound), computed with
    ``hessian`` (the floored ``Sigma1^``): the penalty is exact once ``w1`` exceeds the slope of the
    least cost at scale ``s``, and a task that needs fast joints can cost far more than rest (a
    random singular problem with ``|qd| ~ 70 rad/s`` was scaled to 0.96 with the rest cost alone).
    (Scaling by ``|Sigma1^|`` as well made ``w`` reach 1e8 on problems with large references, and
    DAQP returned suboptimal answers.) ``optimum``: that problem's
    :class:`~qpredund.closed_form.TaskOptimum` with ``hessian``, when the caller has it already.
    """
    rest = float(qp.reference_weight @ (qp.reference_velocity * qp.reference_velocity))
    unit = max(1.0, rest + qp.ee_weight * float(qp.b @ qp.b))
    if hessian is None or qp.n_eq == 0:
        return unit
    if optimum is None:
        from scipy.linalg import LinAlgError

        try:
            optimum = task_optimum(hessian, qp.q, qp.A, qp.b, "Sigma1~")
        except LinAlgError:
            return unit
    slope = float((hessian @ optimum.qdot + qp.q) @ optimum.direction)   # dc/ds at s = 1
    return max(unit, abs(slope)) if np.isfinite(slope) else unit


@dataclass(frozen=True)
class ScaledTaskProgram(DenseQP):
    """The controller's QP in ``x = (qd, s[, sigma])`` (module docstring); ``source`` is cost (3)."""

    source: QuadraticProgram
    task_weight: float

    @property
    def dof(self) -> int:
        return self.source.n

    @property
    def has_relaxation(self) -> bool:
        return self.source.relaxation is not None

    def qdot(self, x: FloatArray) -> FloatArray:
        return x[:self.dof]

    def scale(self, x: FloatArray) -> float:
        """``s`` of a solution ``x``."""
        return float(x[self.dof])

    def sigma(self, x: FloatArray) -> float:
        """``sigma`` of a solution ``x`` (0 without acceleration rows)."""
        return float(x[self.dof + 1]) if self.has_relaxation else 0.0

    def penalty_normalisation(self) -> FloatArray:
        """``d`` for :func:`column_scaled`: 1 for ``qd``, ``c = sqrt(mean diag Sigma1~ / 2w)`` for
        ``s`` (and ``sigma``).

        The penalties' curvature ``2w`` is ~1e4 times cost (3)'s, so posed in ``s`` the Hessian's
        condition number reached 1e12 on a singular arm (floor 1e-6 of the largest eigenvalue) and
        DAQP's answer was 1.7 rad/s off the minimum-norm optimum; in ``(qd, s / c)`` the
        curvatures are of one size. (OSQP, a first-order method with its own scaling, did worse
        on thin feasible sets with it: it solves the QP as posed.)
        """
        n = self.dof
        d = np.ones(self.n)
        mean = float(np.mean(np.diag(self.P)[:n])) if n else 0.0
        d[n:] = math.sqrt(max(mean, 1e-12) / self.P[n, n])
        return d


def scaled_task_program(qp: QuadraticProgram, optimum: TaskOptimum | None = None, *,
                        weight_factor: float = 1.0) -> ScaledTaskProgram:
    """The controller's QP for ``qp`` (module docstring): variables ``x = (qd, s[, sigma])``.

    ``optimum``: ``qp``'s :class:`~qpredund.closed_form.TaskOptimum` with ``Sigma1^`` when the
    caller has it: its certificate skips the eigendecomposition of :func:`floored_hessian` and
    :func:`cost_unit` reuses its factorisation. ``weight_factor`` multiplies ``w`` and ``w1``
    (and so ``W``, ``W1``): the controller raises it when the answer's ``s < 1`` could still grow
    (the slope of cost (3) at the bounded optimum exceeded ``w1``, which :func:`cost_unit`
    estimates without the bounds).
    """
    n = qp.n
    relaxation = qp.relaxation
    size = n + 1 + (relaxation is not None)
    if optimum is not None and optimum.unfloored:
        hessian = qp.P
    else:
        hessian = floored_hessian(qp.P, qp.eigenvalue_floor)
        if hessian is not qp.P:
            optimum = None       # computed with Sigma1^, not the floored Sigma1~
    unit = cost_unit(qp, hessian, optimum)
    unit *= weight_factor
    weight, linear = TASK_WEIGHT * unit, TASK_LINEAR_WEIGHT * unit
    slope = 2.0 * weight + linear              # w (1 - s)^2 + w1 (1 - s) = w s^2 - slope s + c
    P = np.zeros((size, size))
    P[:n, :n] = hessian
    P[n, n] = 2.0 * weight
    q = np.zeros(size)
    q[:n] = qp.q
    q[n] = -slope
    A = np.zeros((qp.n_eq, size))
    A[:, :n] = qp.A
    A[:, n] = -qp.b
    lb = np.zeros(size)
    ub = np.zeros(size)
    lb[:n], ub[:n] = qp.lb, qp.ub
    ub[n] = 1.0
    G = np.zeros((qp.n_in, size))
    G[:, :n] = qp.G
    h = qp.h
    demanding = demanding_rows(qp)
    if demanding.any():
        # G qd <= s h on the rows rest violates: G qd - s h <= 0 (the demanded motion scales).
        G[demanding, n] = -h[demanding]
        h = np.where(demanding, 0.0, h)
    task_rows = task_space_rows(qp)
    if task_rows:
        # g = alpha^T J_n: with J_n qd = s Xd_n the row is s (alpha^T Xd_n) <= h (h >= 0 here,
        # a demanding row having moved its -h onto the s column), i.e. s <= h / coefficient, posed
        # as a unit row on s. On qd it would be linearly dependent on the equality rows (a
        # degenerate active set: ProxQP failed on most steps of a stuck UR5); unnormalised its
        # norm can be 1e-6 (DAQP then returned s = 1 through it); as s's upper bound ProxQP ran
        # to its iteration limit on the thin box. Kept in place, so that the row count holds.
        h = np.array(h, dtype=np.float64, copy=True)
        for k, alpha in task_rows.items():
            coefficient = float(G[k, n] + alpha @ qp.b)
            G[k, :] = 0.0
            if coefficient > 0.0:
                G[k, n] = 1.0
                h[k] = max(float(h[k]), 0.0) / coefficient
            else:
                h[k] = np.inf
    if relaxation is not None:
        P[-1, -1] = 2.0 * weight
        q[-1] = RELAXATION_WEIGHT * slope
        G[:, -1] = -relaxation
        ub[-1] = np.inf
    return ScaledTaskProgram(P=P, q=q, A=A, b=np.zeros(qp.n_eq), lb=lb, ub=ub, G=G, h=h,
                             source=qp, task_weight=weight)


#: A row within this relative distance of the task's row space is a row of the task (a bound on s).
TASK_ROW_TOLERANCE = 1e-12
#: ... of a task ``J_n`` whose QR pivots are all above this fraction of the largest (full row rank).
RANK_TOLERANCE = 1e-9


def task_space_rows(qp: QuadraticProgram) -> dict[int, FloatArray]:
    """``{k: alpha}`` for the finite rows ``g_k = alpha^T J_n`` of ``G`` that lie in the row space
    of the task (to :data:`TASK_ROW_TOLERANCE` of ``|g_k|``), e.g. the
    :mod:`~qpredund.limits.blocked_task` rows; in the controller's QP each one bounds ``s``."""
    if not qp.n_in or not qp.n_eq or qp.n_eq > qp.n:    # more task rows than joints: not full rank
        return {}
    candidates = np.isfinite(qp.h)
    if qp.relaxation is not None:
        candidates &= qp.relaxation <= 0.0        # a relaxable row keeps its sigma column
    finite = np.flatnonzero(candidates)
    if not finite.size:
        return {}
    basis, triangle = np.linalg.qr(qp.A.T)                    # J_n^T = Q R, Q: dof x m
    pivots = np.abs(np.diag(triangle))
    if pivots.min(initial=np.inf) <= RANK_TOLERANCE * pivots.max(initial=0.0):
        return {}     # J_n without full row rank: Q spans more than its row space
    rows = qp.G[finite]
    coefficients = rows @ basis                                # (k, m): Q^T g_k per row
    residual = np.linalg.norm(rows - coefficients @ basis.T, axis=1)
    norms = np.linalg.norm(rows, axis=1)
    hits = np.flatnonzero((norms > 0.0) & (residual <= TASK_ROW_TOLERANCE * norms))
    return {int(finite[i]): scipy.linalg.solve_triangular(triangle, coefficients[i])
            for i in hits}


def demanding_rows(qp: QuadraticProgram) -> np.ndarray:
    """(n_in,) bool: the hard rows that rest violates, ``h < 0`` with no acceleration relaxation
    (a damper below ``d_s`` demanding separation, a position row demanding a return into the
    limits). In the controller's QP they read ``G qd <= s h``: see the module docstring."""
    if not qp.n_in:
        return np.zeros(0, dtype=bool)
    demanding = np.isfinite(qp.h) & (qp.h < 0.0)
    if qp.relaxation is not None:
        demanding &= qp.relaxation <= 0.0
    return demanding
