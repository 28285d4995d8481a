"""QP solver backends, one module each behind one :class:`~qpredund.solvers.base.QPSolver` protocol."""

from __future__ import annotations

from ..errors import InvalidProblem
from .base import QPSolver, SolverOutcome, SolverOutput, SolverSettings
from .daqp_backend import DaqpSolver
from .osqp_backend import OsqpSolver
from .polish import Polished
from .proxsuite_backend import ProxsuiteSolver

BACKENDS: dict[str, type] = {"osqp": OsqpSolver, "proxsuite": ProxsuiteSolver, "daqp": DaqpSolver}


def make_solver(name: str, settings: SolverSettings | None = None, *,
                raw: bool = False) -> QPSolver:
    """A new workspace of the backend called ``name`` (``"osqp"``, ``"proxsuite"`` or
    ``"daqp"``), its answers finished exactly and its infeasibility verdicts checked
    (:class:`.polish.Polished`) unless ``raw``."""
    if name not in BACKENDS:
        from ..result import solver_names
        raise InvalidProblem(f"solver: unknown solver {name!r} (known: {solver_names()})")
    backend = BACKENDS[name](settings)
    return backend if raw else Polished(backend)


__all__ = ["BACKENDS", "DaqpSolver", "OsqpSolver", "ProxsuiteSolver", "QPSolver", "Polished", "SolverOutcome",
           "SolverOutput", "SolverSettings", "make_solver"]
