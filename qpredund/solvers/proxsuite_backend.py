"""ProxSuite (ProxQP, dense backend) through its native API with a persistent workspace.

ProxQP solves ``min 1/2 x'Hx + g'x  s.t.  A x = b,  l <= C x <= u,  l_box <= x <= u_box`` — the
formulation maps one to one (``C = G``, ``l = -inf``, ``u = h``, box = joint-velocity bounds). The
workspace is kept per dimension triple and updated every step with a new preconditioner and the
default proximal parameters, and every solve starts cold from the equality-constrained initial
guess: warm-started from the previous result, ProxQP ran up to 1e5 iterations on a step whose
active set had changed, where a cold start takes 14-50, and state kept from earlier solves changed
the answer.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import proxsuite

from ..qp import DenseQP
from .base import SolverOutcome, SolverOutput, SolverSettings, in_normalised_columns

_proxqp = proxsuite.proxqp

_OUTCOMES = {
    _proxqp.PROXQP_SOLVED: SolverOutcome.SOLVED,
    _proxqp.PROXQP_PRIMAL_INFEASIBLE: SolverOutcome.INFEASIBLE,
}


class ProxsuiteSolver:
    """A persistent ProxQP dense workspace (see the module docstring)."""

    name = "proxsuite"
    warm_starts = False
    exact = False

    def __init__(self, settings: SolverSettings | None = None) -> None:
        self.settings = settings or SolverSettings()
        self._key: tuple[int, int, int] | None = None
        self._workspace: Any = None  # proxsuite's dense QP (untyped), set up with the first problem

    def reset(self) -> None:
        self._key = None
        self._workspace = None

    def clear_warm_start(self) -> None:
        """Every solve starts cold already (module docstring)."""

    def _setup(self, qp: DenseQP) -> None:
        workspace = _proxqp.dense.QP(qp.n, qp.n_eq, qp.n_in, True)
        s = self.settings
        workspace.settings.eps_abs = s.proxsuite_eps
        workspace.settings.eps_rel = 0.0
        # max_iter bounds ProxQP's outer loop only; each outer step may run max_iter_in inner
        # ones (a fuzzed 3-DoF request ran 23.5 million, ~2 minutes). Well-posed 7-DoF problems
        # take under 20 outer iterations here.
        workspace.settings.max_iter = s.proxsuite_max_iter
        workspace.settings.max_iter_in = s.proxsuite_max_iter_in
        workspace.settings.verbose = False
        workspace.settings.eps_primal_inf = 1e-9
        workspace.settings.eps_dual_inf = 1e-12
        workspace.settings.initial_guess = _proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS
        workspace.init(qp.P, qp.q, qp.A, qp.b, qp.G, np.full(qp.n_in, -np.inf), qp.h, qp.lb, qp.ub)
        self._key, self._workspace = (qp.n, qp.n_eq, qp.n_in), workspace

    def solve(self, qp: DenseQP) -> SolverOutput:
        """Solve ``qp``, the controller's QP in normalised columns (:func:`.in_normalised_columns`:
        6-12 iterations on the scenes' steps where posed in ``s`` it took 15-26); an iterate at
        the iteration limit comes back too, for the polish (:mod:`.polish`, which also checks an
        infeasibility verdict: ProxQP's declares some feasible problems with hard-binding bounds
        infeasible, at any threshold)."""
        return in_normalised_columns(qp, self._solve)

    def _solve(self, qp: DenseQP) -> SolverOutput:
        if self._key != (qp.n, qp.n_eq, qp.n_in):
            self._setup(qp)
        else:
            # A new preconditioner and the default proximal parameters every step: kept from
            # earlier solves, they made the same problem's answer depend on the history (2e-3
            # apart on a floored, nearly flat direction).
            s = self._workspace.settings
            self._workspace.update(H=qp.P, g=qp.q, A=qp.A, b=qp.b, C=qp.G,
                                   l=np.full(qp.n_in, -np.inf), u=qp.h, l_box=qp.lb, u_box=qp.ub,
                                   update_preconditioner=True, rho=s.default_rho,
                                   mu_eq=s.default_mu_eq, mu_in=s.default_mu_in)
        self._workspace.solve()
        results = self._workspace.results
        status = results.info.status
        outcome = _OUTCOMES.get(status, SolverOutcome.FAILED)
        iterations = int(results.info.iter)
        if outcome is SolverOutcome.SOLVED:
            return SolverOutput(np.array(results.x, dtype=np.float64), outcome, iterations,
                                f"ProxQP: {status.name}")
        iterate = (np.array(results.x, dtype=np.float64)
                   if status == _proxqp.PROXQP_MAX_ITER_REACHED else None)
        # The next problem should not start from a diverged iterate.
        self.reset()
        return SolverOutput(iterate, outcome, iterations, f"ProxQP: {status.name}")
