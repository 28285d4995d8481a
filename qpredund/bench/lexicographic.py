"""The controller's former path, kept as the benchmark baseline: QP, then LP, then QP again.

Until the task scale became a variable of the one QP (:func:`~qpredund.formulation.scaled_task_program`),
the controller solved cost (3) with ``J_n qd = Xd_n``; when that failed it found the largest
feasible end-effector speed::

    s* = max s   s.t.  J_n qd = s Xd_n,  lb <= qd <= ub,  G qd <= h,  0 <= s <= 1

a linear programme in ``(qd, s)`` solved with HiGHS (``scipy.optimize.linprog``), and solved the QP
again with ``b = (s* - 1e-7) Xd_n``; when that QP did not converge on the thin feasible set, it
returned the LP's vertex. :func:`lexicographic_step` is that path, unchanged, for
``qpredund bench`` to time against the one QP; :func:`largest_task_scale` is also the exact
``s*`` the one QP's penalty is measured against.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import linprog

from ..arrays import FloatArray
from ..controller import checked_solution
from ..formulation import QuadraticProgram
from ..solvers import QPSolver, SolverOutcome

#: Back-off from ``s*`` that made the re-solved QP strictly feasible.
SCALE_MARGIN = 1e-7


@dataclass(frozen=True)
class TaskScale:
    """``scale`` is ``s*`` in [0, 1], or ``None`` when even ``s = 0`` is infeasible; ``qdot`` is
    the LP's joint velocity at ``s*`` (a vertex of the feasible set)."""

    scale: float | None
    detail: str
    qdot: np.ndarray | None = None


def largest_task_scale(qp: QuadraticProgram) -> TaskScale:
    """Solve the LP of the module docstring for ``qp``."""
    n = qp.n
    objective = np.zeros(n + 1)
    objective[-1] = -1.0
    equality = np.hstack([qp.A, -qp.b[:, None]])
    bounds = [(None if not np.isfinite(lo) else lo, None if not np.isfinite(hi) else hi)
              for lo, hi in zip(qp.lb, qp.ub)] + [(0.0, 1.0)]
    kwargs = {}
    if qp.n_in:
        finite = np.isfinite(qp.h)
        kwargs = {"A_ub": np.hstack([qp.G[finite], np.zeros((int(finite.sum()), 1))]),
                  "b_ub": qp.h[finite]}
    solution = linprog(objective, A_eq=equality, b_eq=np.zeros(qp.n_eq), bounds=bounds,
                       method="highs", **kwargs)
    if solution.status == 2:
        return TaskScale(None, "no joint velocity within the bounds and constraints, even at rest")
    if solution.status != 0:
        return TaskScale(None, f"task-scale LP failed: {solution.message}")
    return TaskScale(float(np.clip(solution.x[-1], 0.0, 1.0)), "largest feasible task scale",
                     np.asarray(solution.x[:n], dtype=np.float64))


@dataclass(frozen=True)
class LexicographicAnswer:
    """``qdot`` (``None``: no answer), ``status`` (``ok``, ``scaled``, ``vertex``: the LP's vertex,
    ``infeasible``, ``failed``) and the task scale."""

    qdot: FloatArray | None
    status: str
    task_scale: float


def _solved(backend: QPSolver, qp: QuadraticProgram) -> tuple[FloatArray | None, SolverOutcome]:
    output = backend.solve(qp)
    x = (checked_solution(qp, output.x, qp.b) if output.outcome is SolverOutcome.SOLVED else None)
    return x, output.outcome


def lexicographic_step(backend: QPSolver, qp: QuadraticProgram) -> LexicographicAnswer:
    """The former controller's answer to ``qp`` (module docstring)."""
    qdot, outcome = _solved(backend, qp)
    if qdot is None and outcome is SolverOutcome.FAILED:
        backend.reset()   # one cold retry: a stale warm start can stall ADMM
        qdot, outcome = _solved(backend, qp)
    if qdot is not None:
        return LexicographicAnswer(qdot, "ok", 1.0)
    scale = largest_task_scale(qp)
    if scale.scale is None:
        return LexicographicAnswer(None, "infeasible", 0.0)
    if scale.scale >= 1.0 - SCALE_MARGIN:
        return LexicographicAnswer(None, "failed", 0.0)
    task_scale = max(0.0, scale.scale - SCALE_MARGIN)
    scaled = replace(qp, b=task_scale * qp.b)
    qdot, _ = _solved(backend, scaled)
    if qdot is not None:
        return LexicographicAnswer(qdot, "scaled", task_scale)
    at_scale = replace(qp, b=scale.scale * qp.b)
    vertex = checked_solution(at_scale, scale.qdot, at_scale.b)
    if vertex is not None:
        return LexicographicAnswer(vertex, "vertex", scale.scale)
    return LexicographicAnswer(None, "failed", 0.0)
