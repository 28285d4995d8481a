"""OSQP through its native API with a persistent workspace.

OSQP solves ``min 1/2 x'Px + q'x  s.t.  l <= C x <= u``; the QP of :mod:`qpredund.formulation` is
stacked as ``C = [A; I; G]``, ``l = [b; lb; -inf]``, ``u = [b; ub; h]``. The sparsity pattern is
fixed per dimension triple ``(n, n_eq, n_in)`` (dense ``A`` and ``G`` blocks, the identity, the upper
triangle of ``P``), so a later call with the same dimensions only updates the values and OSQP
warm-starts from its previous iterate.

On the controller's task-scale QP (:class:`~qpredund.formulation.ScaledTaskProgram`) without
acceleration rows OSQP solves for ``t = c s`` instead of ``s``, ``c = sqrt(P_ss / mean diag
Sigma1~)``: the penalty's curvature and slope (~1e4 times cost (3)'s) otherwise set OSQP's
relative tolerances, and its answer is off along nearly flat directions of cost (3) (a UR5's wrist
roll: 7e-2 rad/s, 6e-3 after the controller's KKT polish; rescaled: 5e-14). Where that variant
fails (thin feasible sets of scaled steps) the same step is solved once more as posed. With
acceleration rows ``sigma`` keeps the penalty-sized weights and the rescaled variant was worse, so
that QP is solved as posed. Measured in docs/one-qp.md ("OSQP on the one QP"); OSQP is still not
held to the controller's accuracy tests.
"""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp

from ..formulation import DenseQP, ScaledTaskProgram
from .base import SolverOutcome, SolverOutput, SolverSettings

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


def task_scale_variable(qp: DenseQP) -> tuple[int, float] | None:
    """``(index of s, c)`` of ``t = c s`` for a :class:`ScaledTaskProgram` (module docstring),
    else ``None``."""
    if not isinstance(qp, ScaledTaskProgram) or qp.dof == 0 or qp.has_relaxation:
        # With acceleration rows sigma keeps the penalty-sized weights: measured worse rescaled
        # (harvest_panda 2.7e-3 rad/s off DAQP against 2.6e-9 as posed).
        return None
    n = qp.dof
    joints = float(np.mean(np.diag(qp.P)[:n]))
    if not joints > 0.0 or not qp.P[n, n] > 0.0:
        return None
    return n, float(np.sqrt(qp.P[n, n] / joints))


def rescaled(qp: DenseQP, index: int, factor: float) -> DenseQP:
    """``qp`` in ``x'`` with ``x_index = x'_index / factor`` (the other variables unchanged)."""
    D = np.ones(qp.n)
    D[index] = 1.0 / factor
    return DenseQP(P=D[:, None] * qp.P * D[None, :], q=qp.q * D, A=qp.A * D[None, :], b=qp.b,
                   lb=qp.lb / D, ub=qp.ub / D, G=qp.G * D[None, :] if qp.n_in else qp.G, h=qp.h)


def _to_scaled(iterate: tuple[np.ndarray, np.ndarray], qp: DenseQP, index: int,
               factor: float) -> tuple[np.ndarray, np.ndarray]:
    """An iterate ``(x, y)`` of ``qp`` as posed, for ``rescaled(qp, index, factor)``: ``t = c s``,
    and the dual of the bound row ``lb <= s <= ub`` divided by ``c``."""
    x, y = iterate[0].copy(), iterate[1].copy()
    if x.shape != (qp.n,) or y.shape != (qp.n_eq + qp.n + qp.n_in,):
        return x, y
    x[index] *= factor
    y[qp.n_eq + index] /= factor
    return x, y


def _from_scaled(iterate: tuple[np.ndarray, np.ndarray] | None, qp: DenseQP, index: int,
                 factor: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The inverse of :func:`_to_scaled`."""
    if iterate is None:
        return None
    x, y = iterate[0].copy(), iterate[1].copy()
    x[index] /= factor
    y[qp.n_eq + index] *= factor
    return x, y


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
        #: the last answer's primal and dual iterate in the posed coordinates (task-scale QPs)
        self._iterate: tuple[np.ndarray, np.ndarray] | None = None

    def reset(self) -> None:
        self._pattern = None
        self._workspace = None
        self._iterate = None

    def clear_warm_start(self) -> None:
        """The next solve starts cold but keeps the set-up workspace (no new factorisation).

        OSQP's adaptive step size rho persists between solves and steers the next one, so it goes
        back to its set-up value along with a zero iterate.
        """
        self._iterate = None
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

    def solve(self, qp: DenseQP, *, robust: bool = False) -> SolverOutput:
        """Solve ``qp`` (a task-scale QP in ``t = c s``, then as posed if that fails: module
        docstring); ``robust`` sets up afresh (a cold start) first."""
        variable = task_scale_variable(qp)
        if variable is None:
            self._iterate = None
            return self._solve(qp, robust=robust)
        index, factor = variable
        # The last answer, in the posed coordinates, warm-starts both variants consistently
        # (c changes from step to step).
        start = None if robust else self._iterate
        output = self._solve(rescaled(qp, index, factor), robust=robust,
                             start=None if start is None else _to_scaled(start, qp, index, factor))
        if output.outcome is SolverOutcome.SOLVED and output.x is not None:
            self._iterate = _from_scaled(self._native_iterate(), qp, index, factor)
            x = output.x.copy()
            x[index] /= factor
            return SolverOutput(x, output.outcome, output.iterations, output.detail)
        if output.outcome is SolverOutcome.INFEASIBLE:
            self._iterate = None
            return output
        retry = self._solve(qp, start=start)
        self._iterate = (self._native_iterate() if retry.outcome is SolverOutcome.SOLVED
                         else None)
        return SolverOutput(retry.x, retry.outcome, output.iterations + retry.iterations,
                            f"{retry.detail} (rescaled task scale: {output.detail})")

    def _native_iterate(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self._workspace is None:
            return None
        solution = self._workspace._solver.solution
        return np.array(solution.x, dtype=np.float64), np.array(solution.y, dtype=np.float64)

    def _solve(self, qp: DenseQP, *, robust: bool = False,
               start: tuple[np.ndarray, np.ndarray] | None = None) -> SolverOutput:
        if robust:
            self.reset()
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
        if start is not None and start[0].shape == (qp.n,) and start[1].shape == (
                qp.n_eq + qp.n + qp.n_in,):
            native.warm_start(start[0], start[1])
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
