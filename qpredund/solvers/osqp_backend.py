"""OSQP through its native API with a persistent workspace.

OSQP solves ``min 1/2 x'Px + q'x  s.t.  l <= C x <= u``; the QP of :mod:`qpredund.formulation` is
stacked as ``C = [A; I; G]``, ``l = [b; lb; -inf]``, ``u = [b; ub; h]``. The sparsity pattern is
fixed per dimension triple ``(n, n_eq, n_in)`` (dense ``A`` and ``G`` blocks, the identity, the upper
triangle of ``P``), so a later call with the same dimensions only updates the values and OSQP
warm-starts from its previous iterate.
"""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp

from ..qp import DenseQP
from .base import SolverOutcome, SolverOutput, SolverSettings, in_normalised_columns

_INFINITY = 1e30  # OSQP_INFTY: OSQP treats bounds beyond it as absent

_OUTCOMES = {
    osqp.SolverStatus.OSQP_SOLVED: SolverOutcome.SOLVED,
    osqp.SolverStatus.OSQP_SOLVED_INACCURATE: SolverOutcome.SOLVED,
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE: SolverOutcome.INFEASIBLE,
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE: SolverOutcome.INFEASIBLE,
}


class _Pattern:
    """Index arrays that gather the CSC values of ``P`` (upper triangle) and ``C`` from dense blocks.

    ``C``'s dense buffer keeps its identity block between calls; only ``A`` and ``G`` are copied in.
    """

    def __init__(self, n: int, n_eq: int, n_in: int) -> None:
        self.key = (n, n_eq, n_in)
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))           # CSC: column-major, rows ascending
        p_rows, p_cols = rows[order], cols[order]
        self.p_rows = p_rows
        self.p_flat = p_rows * n + p_cols
        self.p_indptr = np.concatenate([[0], np.cumsum(np.arange(1, n + 1))])
        per_column = n_eq + 1 + n_in
        c_rows = np.concatenate([np.concatenate([np.arange(n_eq), [n_eq + j],
                                                 n_eq + n + np.arange(n_in)]) for j in range(n)])
        self.c_rows = c_rows.astype(np.int64)
        self.c_flat = self.c_rows * n + np.repeat(np.arange(n), per_column)
        self.c_indptr = np.arange(0, n * per_column + 1, per_column)
        self.c_shape = (n_eq + n + n_in, n)
        self._dense = np.zeros(self.c_shape)
        self._dense[n_eq:n_eq + n] = np.eye(n)
        self.n, self.n_eq = n, n_eq

    def p_values(self, P: np.ndarray) -> np.ndarray:
        return P.ravel()[self.p_flat]

    def c_values(self, qp: DenseQP) -> np.ndarray:
        self._dense[:self.n_eq] = qp.A
        if qp.n_in:
            self._dense[self.n_eq + self.n:] = qp.G
        return self._dense.ravel()[self.c_flat]

    def p_matrix(self, P: np.ndarray) -> sp.csc_matrix:
        return sp.csc_matrix((self.p_values(P), self.p_rows, self.p_indptr), shape=(self.n, self.n))

    def c_matrix(self, qp: DenseQP) -> sp.csc_matrix:
        return sp.csc_matrix((self.c_values(qp), self.c_rows, self.c_indptr), shape=self.c_shape)


def _bounds(qp: DenseQP, lower: np.ndarray | None = None,
            upper: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``l = [b; lb; -inf]``, ``u = [b; ub; h]`` clipped to OSQP's infinity, into ``lower``/``upper``
    when given (the workspace's buffers: no allocation per step)."""
    n_eq, n = qp.n_eq, qp.n
    size = n_eq + n + qp.n_in
    lower = np.empty(size) if lower is None else lower
    upper = np.empty(size) if upper is None else upper
    lower[:n_eq] = qp.b
    upper[:n_eq] = qp.b
    lower[n_eq:n_eq + n] = qp.lb
    upper[n_eq:n_eq + n] = qp.ub
    lower[n_eq + n:] = -_INFINITY
    upper[n_eq + n:] = qp.h
    np.maximum(lower, -_INFINITY, out=lower)
    np.minimum(upper, _INFINITY, out=upper)
    return lower, upper


class OsqpSolver:
    """A persistent OSQP workspace (see the module docstring)."""

    name = "osqp"
    warm_starts = True
    exact = False

    def __init__(self, settings: SolverSettings | None = None) -> None:
        self.settings = settings or SolverSettings()
        self._pattern: _Pattern | None = None
        self._workspace: osqp.OSQP | None = None
        self._fresh = False

    def reset(self) -> None:
        self._pattern = None
        self._workspace = None

    def clear_warm_start(self) -> None:
        """The next solve starts cold but keeps the set-up workspace (no new factorisation).

        OSQP's adaptive step size rho persists between solves and steers the next one, so it goes
        back to its set-up value along with a zero iterate.
        """
        if self._workspace is None or self._pattern is None:
            return
        native = self._workspace._solver
        native.update_rho(self._workspace.settings.rho)
        native.warm_start(np.zeros(self._pattern.n), np.zeros(self._pattern.c_shape[0]))

    def _setup(self, qp: DenseQP) -> None:
        pattern = _Pattern(qp.n, qp.n_eq, qp.n_in)
        workspace = osqp.OSQP()
        lower, upper = _bounds(qp)
        self._lower, self._upper = lower.copy(), upper.copy()
        s = self.settings
        workspace.setup(pattern.p_matrix(qp.P), qp.q, pattern.c_matrix(qp), lower, upper,
                        verbose=False, eps_abs=s.osqp_eps, eps_rel=s.osqp_eps, max_iter=s.osqp_max_iter,
                        polishing=s.osqp_polish, polish_refine_iter=s.osqp_polish_refine_iter,
                        warm_starting=True,
                        # A fixed rho-update interval: the default (0) derives it from the measured
                        # setup time, which makes iterates depend on machine load, and stalled
                        # some feasible problems at max_iter in the hypothesis tests.
                        adaptive_rho_interval=25,
                        eps_prim_inf=1e-7, eps_dual_inf=1e-7)
        self._pattern, self._workspace = pattern, workspace
        self._fresh = True  # set up with this QP's values: the first solve needs no update

    def solve(self, qp: DenseQP) -> SolverOutput:
        """Solve ``qp``, the controller's QP in normalised columns (:func:`.in_normalised_columns`,
        docs/one-qp.md: posed in ``s`` OSQP's tolerances, relative to a gradient the penalty's
        slope dominates, left it 0.12 rad/s off on a UR5's weakly seen wrist; scaled, 4e-8); an
        iterate at the iteration limit comes back too, for the polish (:mod:`.polish`)."""
        return in_normalised_columns(qp, self._solve)

    def _solve(self, qp: DenseQP) -> SolverOutput:
        if self._pattern is None or self._pattern.key != (qp.n, qp.n_eq, qp.n_in):
            try:
                self._setup(qp)
            except (osqp.OSQPException, ValueError) as exc:  # OSQP's own data validation
                self.reset()
                return SolverOutput(None, SolverOutcome.FAILED, 0, f"OSQP: setup rejected the data ({exc})")
        # The extension object behind osqp.OSQP: its Python wrapper rebuilds a namespace of every
        # info field and re-reads OSQP_INFTY on each call, which costs more than a 7-DoF solve.
        assert self._workspace is not None and self._pattern is not None  # set up above
        native = self._workspace._solver
        if self._fresh:
            self._fresh = False
        else:
            lower, upper = _bounds(qp, self._lower, self._upper)
            flags = (native.update_data_vec(q=qp.q, l=lower, u=upper),
                     native.update_data_mat(P_x=self._pattern.p_values(qp.P), P_i=None,
                                            A_x=self._pattern.c_values(qp), A_i=None))
            if any(flags):
                # A rejected update leaves the previous problem in the workspace: never solve it.
                self.reset()
                return SolverOutput(None, SolverOutcome.FAILED, 0,
                                    f"OSQP: update rejected the data (exit flags {flags})")
        native.solve()
        info = native.info
        status = osqp.SolverStatus(info.status_val)
        outcome = _OUTCOMES.get(status, SolverOutcome.FAILED)
        if outcome is not SolverOutcome.SOLVED:
            # At the iteration limit the iterate usually has the right active set (OSQP stalls on
            # thin feasible sets): the controller may certify it by the KKT polish.
            iterate = (np.array(native.solution.x, dtype=np.float64)
                       if status is osqp.SolverStatus.OSQP_MAX_ITER_REACHED else None)
            # A failed iterate is a poor start for the next, different problem.
            native.warm_start(np.zeros(qp.n), np.zeros(qp.n_eq + qp.n + qp.n_in))
            return SolverOutput(iterate, outcome, int(info.iter), f"OSQP: {info.status}")
        polished = "ok" if info.status_polish == 1 else "not applied"
        return SolverOutput(np.array(native.solution.x, dtype=np.float64), outcome, int(info.iter),
                            f"OSQP: {info.status}, polish {polished}")
