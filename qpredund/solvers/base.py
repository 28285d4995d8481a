"""What every QP solver backend returns, and the settings they share."""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Protocol

from ..arrays import FloatArray
from ..errors import InvalidProblem
from ..formulation import ScaledTaskProgram
from ..qp import DenseQP, column_scaled


class SolverOutcome(enum.Enum):
    """A backend's verdict, before the controller checks the answer itself."""

    SOLVED = "solved"
    INFEASIBLE = "infeasible"   # primal infeasible (the bounds cannot meet the task)
    FAILED = "failed"           # iteration limit, numerical trouble, dual infeasible


@dataclass(frozen=True)
class SolverSettings:
    """Tolerances and iteration limits of the backends (ranges: :data:`SETTING_RANGES`).

    Every answer is the exact optimum of a certified active set (:mod:`.polish`), so an iterative
    solver's tolerance decides how good its guess of that set is, and its iteration limit what a
    step costs where it converges slowly (docs/one-qp.md, "Every solver exact"): OSQP at 1e-6 with
    its own polishing and at most 1000 iterations guessed right on all but 204 of the 3319 solver
    steps of 7 scenes (all 204 on the stuck UR5 scenes), where at 1e-8 and 20000 iterations it ran
    to the limit there (55 ms a step); ProxQP runs at 1e-8 absolute (cold-started, see its module). DAQP
    (active set) is exact on its final active set; ``daqp_primal_tol`` is how far an inactive row
    may be violated (a tighter 1e-12 declared a feasible step infeasible).
    """

    osqp_eps: float = 1e-6
    osqp_polish: bool = True
    osqp_polish_refine_iter: int = 20
    proxsuite_eps: float = 1e-8
    proxsuite_max_iter: int = 1_000
    proxsuite_max_iter_in: int = 200
    osqp_max_iter: int = 1_000
    daqp_primal_tol: float = 1e-9
    daqp_iter_limit: int = 1_000

    def __post_init__(self) -> None:
        """Every field within :data:`SETTING_RANGES` (or a bool where one is due); else
        :class:`~qpredund.InvalidProblem` naming the field, its value and the range."""
        for name, (low, high) in SETTING_RANGES.items():
            value = getattr(self, name)
            integral = isinstance(low, int)
            kind = int if integral else (int, float)
            if isinstance(value, bool) or not isinstance(value, kind) or not low <= value <= high:
                what, span = (("an integer", f"[{low}, {high}]") if integral
                              else ("a number", f"[{low:g}, {high:g}]"))
                raise InvalidProblem(f"settings.{name}: must be {what} in {span}, got {value!r}")
        if not isinstance(self.osqp_polish, bool):
            raise InvalidProblem(f"settings.osqp_polish: must be true or false, got "
                                 f"{self.osqp_polish!r}")


#: The accepted range of each numeric :class:`SolverSettings` field. Tolerances: below ~1e-14 a
#: solver cannot meet them in floating point (it would end at its iteration limit), above 1e-2
#: they say nothing about the answer; iteration limits: at least one, at most ~a minute's work.
SETTING_RANGES: dict[str, tuple[float, float]] = {
    "osqp_eps": (1e-14, 1e-2),
    "osqp_polish_refine_iter": (0, 1_000),
    "proxsuite_eps": (1e-14, 1e-2),
    "proxsuite_max_iter": (1, 1_000_000),
    "proxsuite_max_iter_in": (1, 100_000),
    "osqp_max_iter": (1, 10_000_000),
    "daqp_primal_tol": (1e-15, 1e-3),
    "daqp_iter_limit": (1, 10_000_000),
}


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
    #: Whether an answer is the exact optimum of its final active set (an active-set method,
    #: or an iterative one finished by :class:`~.polish.Polished`).
    exact: bool

    def solve(self, qp: DenseQP) -> SolverOutput:
        """Solve ``qp``."""

    def reset(self) -> None:
        """Forget the workspace and the warm start (the next call sets up again)."""

    def clear_warm_start(self) -> None:
        """Make the next solve start cold, keeping what set-up can be kept."""


def in_normalised_columns(qp: DenseQP, solve: Callable[[DenseQP], SolverOutput]) -> SolverOutput:
    """``solve(qp)``, a :class:`~qpredund.formulation.ScaledTaskProgram` posed in
    ``(qd, s / c[, sigma / c])`` (:meth:`~qpredund.formulation.ScaledTaskProgram.penalty_normalisation`)
    and its answer mapped back: the task-scale penalty's curvature and slope, ~1e4 times cost
    (3)'s, then have the size of cost (3)'s. (DAQP factorises the Hessian, whose condition number
    posed in ``s`` reached 1e12 on a singular arm; OSQP's tolerances are relative to the
    gradient, which posed in ``s`` the penalty's slope dominates.)"""
    if not isinstance(qp, ScaledTaskProgram):
        return solve(qp)
    d = qp.penalty_normalisation()
    output = solve(column_scaled(qp, d))
    return output if output.x is None else replace(output, x=output.x * d)
