"""QP solver backends, one module each behind one :class:`~qpredund.solvers.base.QPSolver` protocol."""

from __future__ import annotations

from .base import QPSolver, SolverOutcome, SolverOutput, SolverSettings
from .osqp_backend import OsqpSolver
from .proxsuite_backend import ProxsuiteSolver

BACKENDS: dict[str, type] = {"osqp": OsqpSolver, "proxsuite": ProxsuiteSolver}


def make_solver(name: str, settings: SolverSettings | None = None) -> QPSolver:
    """A new workspace of the backend called ``name`` (``"osqp"`` or ``"proxsuite"``)."""
    return BACKENDS[name](settings)


__all__ = ["BACKENDS", "OsqpSolver", "ProxsuiteSolver", "QPSolver", "SolverOutcome",
           "SolverOutput", "SolverSettings", "make_solver"]
