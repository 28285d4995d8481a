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
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .problem import FloatArray, Problem


@dataclass(frozen=True)
class QuadraticProgram:
    """``min 1/2 x'Px + q'x  s.t.  A x = b,  lb <= x <= ub,  G x <= h`` (G, h may be empty).

    Also keeps ``sigma1`` and ``sigma2`` (reference terms only, Eq. (9)) because the Moore-Penrose
    variants of Figs. 4-5 use them, and the stacked reference terms (``reference_jacobian``,
    ``reference_velocity``, ``reference_weight`` per row) to evaluate cost (3).
    """

    P: FloatArray
    q: FloatArray
    A: FloatArray
    b: FloatArray
    lb: FloatArray
    ub: FloatArray
    G: FloatArray
    h: FloatArray
    sigma1: FloatArray
    sigma2: FloatArray
    reference_jacobian: FloatArray
    reference_velocity: FloatArray
    reference_weight: FloatArray

    @property
    def n(self) -> int:
        return int(self.P.shape[0])

    @property
    def n_eq(self) -> int:
        return int(self.A.shape[0])

    @property
    def n_in(self) -> int:
        return int(self.G.shape[0])

    def with_task_scale(self, scale: float) -> "QuadraticProgram":
        """The same QP with ``b = scale * Xd_n`` (the scaled task of infeasible bounds).

        ``q`` keeps ``Sigma2^`` of the unscaled ``Xd_n``: on ``A x = s b`` the ``k_n`` term is a
        constant either way, so the minimiser is the same.
        """
        return replace(self, b=scale * self.b)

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


def formulate(problem: Problem) -> QuadraticProgram:
    """Build the QP of cost (3) for ``problem`` (Eqs. (9), (12)-(15)); see the module docstring."""
    n = problem.dof
    jacobian = problem.reference_jacobian
    weighted = jacobian.T * (2.0 * problem.reference_weight)   # sum_i 2 k_i J_i' as one block
    sigma1 = weighted @ jacobian
    sigma2 = weighted @ problem.reference_velocity
    ee_weighted = problem.ee_jacobian.T * (2.0 * problem.ee_weight)
    hessian = sigma1 + ee_weighted @ problem.ee_jacobian
    # Symmetrise: the products are symmetric only up to rounding, and ProxQP reads the whole
    # matrix.
    hessian += hessian.T
    hessian *= 0.5
    linear = -(sigma2 + ee_weighted @ problem.ee_velocity)
    if problem.inequality_matrix is None:
        G, h = np.zeros((0, n)), np.zeros(0)
    else:
        G, h = problem.inequality_matrix, problem.inequality_bound
    return QuadraticProgram(P=hessian, q=linear, A=problem.ee_jacobian, b=problem.ee_velocity,
                            lb=problem.lower_bounds(), ub=problem.upper_bounds(), G=G, h=h,
                            sigma1=sigma1, sigma2=sigma2, reference_jacobian=jacobian,
                            reference_velocity=problem.reference_velocity,
                            reference_weight=problem.reference_weight)
