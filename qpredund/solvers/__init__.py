"""QP solver backends, one module each behind one :class:`~qpredund.solvers.base.QPSolver` protocol."""

from __future__ import annotations

from .base import QPSolver, SolverOutcome, SolverOutput, SolverSettings
from .daqp_backend import DaqpSolver
from .osqp_backend import OsqpSolver
from .proxsuite_backend import ProxsuiteSolver

BACKENDS: dict[str, type] = {"osqp": OsqpSolver, "proxsuite": ProxsuiteSolver, "daqp": DaqpSolver}


def make_solver(name: str, settings: SolverSettings | None = None) -> QPSolver:
    """A new workspace of the backend called ``name`` (``"osqp"``, ``"proxsuite"`` or ``"daqp"``)."""
    return BACKENDS[name](settings)


__all__ = ["BACKENDS", "DaqpSolver", "OsqpSolver", "ProxsuiteSolver", "QPSolver", "SolverOutcome",
           "SolverOutput", "SolverSettings", "make_solver"]
