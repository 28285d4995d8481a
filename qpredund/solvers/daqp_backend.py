"""DAQP (a dual active-set solver for small dense QPs) through its ``daqp.Model`` workspace.

DAQP solves ``min 1/2 x'Hx + f'x  s.t.  blower <= [I; A] x <= bupper`` with a sense flag per row; the
QP of :mod:`qpredund.formulation` maps as ``A = [A_eq; G]``, ``bupper = [ub; b; h]``,
``blower = [lb; b; -inf]``, the equality rows flagged ``5`` (equality) and the first ``n`` entries
being the simple bounds. ``H`` must be positive definite, which the controller's QP is
(:func:`~qpredund.formulation.floored_hessian` and the penalties of ``s`` and ``sigma``).

Why it suits the controller: the QPs are small and dense with a few active rows, and a dual
active-set method gives the exact solution of its final active set (no tolerance-driven iterate),
so warm and cold starts agree to rounding. The workspace is kept per dimension triple; a later
call updates the data and DAQP starts from the previous active set (a warm start that changes the
iteration count, never the answer of these strictly convex QPs).
"""

from __future__ import annotations

import daqp
import numpy as np

from ..qp import DenseQP
from .base import SolverOutcome, SolverOutput, SolverSettings, in_normalised_columns

#: DAQP exit flags: > 0 solved; -1 primal infeasible; -2 cycling; -3 unbounded; -4 iteration limit;
#: -5 non-convex; -6 overdetermined initial active set.
_INFEASIBLE = -1
_EQUALITY = 5


class DaqpSolver:
    """A persistent DAQP workspace (see the module docstring)."""

    name = "daqp"
    warm_starts = True
    exact = True

    def __init__(self, settings: SolverSettings | None = None) -> None:
        self.settings = settings or SolverSettings()
        self._key: tuple[int, int, int] | None = None
        self._model: daqp.Model | None = None
        self._cold = False

    def reset(self) -> None:
        self._key = None
        self._model = None

    def clear_warm_start(self) -> None:
        """The next solve starts from the empty active set (the given senses)."""
        self._cold = True

    def _data(self, qp: DenseQP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        A = np.vstack([qp.A, qp.G]) if qp.n_in else qp.A
        upper = np.concatenate([qp.ub, qp.b, qp.h])
        lower = np.concatenate([qp.lb, qp.b, np.full(qp.n_in, -np.inf)])
        return np.ascontiguousarray(A), upper, lower

    def _sense(self, qp: DenseQP) -> np.ndarray:
        sense = np.zeros(qp.n + qp.n_eq + qp.n_in, dtype=np.int32)
        sense[qp.n:qp.n + qp.n_eq] = _EQUALITY
        return sense

    def solve(self, qp: DenseQP) -> SolverOutput:
        """Solve ``qp``.

        A :class:`~qpredund.formulation.ScaledTaskProgram` is solved in ``(qd, s / c[, sigma /
        c])`` (:meth:`~qpredund.formulation.ScaledTaskProgram.penalty_normalisation`): a dual
        method factorises the Hessian, and the penalties' curvature made it ill-conditioned.
        """
        return in_normalised_columns(qp, self._solve)

    def _solve(self, qp: DenseQP) -> SolverOutput:
        key = (qp.n, qp.n_eq, qp.n_in)
        A, upper, lower = self._data(qp)
        if self._model is None or self._key != key:
            model = daqp.Model()
            s = self.settings
            flag, _ = model.setup(np.ascontiguousarray(qp.P), qp.q, A, upper, lower, self._sense(qp))
            if flag < 0:
                self.reset()
                # -1 at set-up: a row or bound with lower > upper (e.g. a zero row with h < 0)
                return SolverOutput(None, _outcome(flag), 0, f"DAQP: setup failed (exit flag {flag})")
            model.settings = {"primal_tol": s.daqp_primal_tol, "iter_limit": s.daqp_iter_limit,
                              "eps_prox": 0.0}
            self._model, self._key, self._cold = model, key, False
        else:
            sense = self._sense(qp) if self._cold else None
            self._cold = False
            flag = self._model.update(H=np.ascontiguousarray(qp.P), f=qp.q, A=A, bupper=upper,
                                      blower=lower, sense=sense)
            if flag < 0:
                self.reset()
                return SolverOutput(None, _outcome(flag), 0, f"DAQP: update failed (exit flag {flag})")
        x, _, exitflag, info = self._model.solve()
        iterations = int(info["iterations"])
        if exitflag > 0:
            return SolverOutput(np.array(x, dtype=np.float64), SolverOutcome.SOLVED, iterations,
                                "DAQP: solved")
        # A failed solve leaves a poor active set for the next, different problem.
        self.reset()
        return SolverOutput(None, _outcome(exitflag), iterations, f"DAQP: exit flag {exitflag}")


def _outcome(flag: int) -> SolverOutcome:
    """A failed set-up, update or solve: -1 (at set-up, a row or bound with lower > upper) is
    primal infeasibility, a certificate; anything else a failure."""
    return SolverOutcome.INFEASIBLE if flag == _INFEASIBLE else SolverOutcome.FAILED
