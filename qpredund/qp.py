"""The dense QP every solver backend takes, below the solvers and the formulation.

``min 1/2 x'Px + q'x  s.t.  A x = b,  lb <= x <= ub,  G x <= h``: the formulation
(:mod:`qpredund.formulation`) builds it, a backend (:mod:`qpredund.solvers`) solves it without
knowing what its variables mean, and the controller chooses how its columns are scaled.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arrays import FloatArray


@dataclass(frozen=True)
class DenseQP:
    """``min 1/2 x'Px + q'x  s.t.  A x = b,  lb <= x <= ub,  G x <= h`` (G, h may be empty): what
    every solver backend takes."""

    P: FloatArray
    q: FloatArray
    A: FloatArray
    b: FloatArray
    lb: FloatArray
    ub: FloatArray
    G: FloatArray
    h: FloatArray

    @property
    def n(self) -> int:
        return int(self.P.shape[0])

    @property
    def n_eq(self) -> int:
        return int(self.A.shape[0])

    @property
    def n_in(self) -> int:
        return int(self.G.shape[0])

    def rows_hold(self, x: FloatArray, tolerance: float) -> bool:
        """Whether ``G x <= h`` holds on every finite row to ``tolerance * max(1, |h_k|)``
        (rows with ``h = +inf`` are absent)."""
        if not self.n_in:
            return True
        finite = np.isfinite(self.h)
        excess = self.G[finite] @ x - self.h[finite]
        return not (excess > tolerance * np.maximum(1.0, np.abs(self.h[finite]))).any()


def column_scaled(qp: DenseQP, d: FloatArray) -> DenseQP:
    """``qp`` in the variables ``y = x / d`` (``x = d y``): the same QP with columns scaled."""
    return DenseQP(P=qp.P * np.outer(d, d), q=qp.q * d, A=qp.A * d, b=qp.b, lb=qp.lb / d,
                   ub=qp.ub / d, G=qp.G * d, h=qp.h)
