"""What every QP solver backend returns, and the settings they share."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

from ..arrays import FloatArray
from ..qp import DenseQP


class SolverOutcome(enum.Enum):
    """A backend's verdict, before the controller checks the answer itself."""

    SOLVED = "solved"
    INFEASIBLE = "infeasible"   # primal infeasible (the bounds cannot meet the task)
    FAILED = "failed"           # iteration limit, numerical trouble, dual infeasible


@dataclass(frozen=True)
class SolverSettings:
    """Tolerances shared by the backends.

    The defaults make the QP agree with Eq. (21) to 1e-6 relative when no bound binds, also on
    Hessians with condition numbers near 1e6: OSQP's defaults (1e-3) are far too loose for that, so
    it runs at 1e-8 and polishes with 20 refinement steps (5 left 5e-5 errors there); ProxQP runs
    at 1e-8 absolute (cold-started, see its module). DAQP (active set) is exact on its final active set;
    ``daqp_primal_tol`` is how far an inactive row may be violated.
    """

    osqp_eps: float = 1e-8
    osqp_polish: bool = True
    osqp_polish_refine_iter: int = 20
    proxsuite_eps: float = 1e-8
    proxsuite_max_iter: int = 1_000
    proxsuite_max_iter_in: int = 200
    osqp_max_iter: int = 20_000
    daqp_primal_tol: float = 1e-9
    daqp_iter_limit: int = 1_000


@dataclass(frozen=True)
class SolverOutput:
    x: FloatArray | None
    outcome: SolverOutcome
    iterations: int
    detail: str


class QPSolver(Protocol):
    """A persistent solver workspace: set up on the first call, updated and warm-started after."""

    name: str
    #: Whether a solve starts from the previous one (then a failure is retried cold once).
    warm_starts: bool
    #: Whether an answer is the exact optimum of its final active set (an active-set method);
    #: an iterative solver's iterate is polished by the controller (:mod:`.polish`).
    exact: bool

    def solve(self, qp: DenseQP, *, robust: bool = False) -> SolverOutput:
        """Solve ``qp``; ``robust``: the problem is known to be feasible and the last verdict was
        not to be trusted, so trade speed for reliability (a cold start, safer settings)."""

    def reset(self) -> None:
        """Forget the workspace and the warm start (the next call sets up again)."""

    def clear_warm_start(self) -> None:
        """Make the next solve start cold, keeping what set-up can be kept."""
