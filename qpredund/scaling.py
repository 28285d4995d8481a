"""The largest feasible end-effector speed when the bounds cannot meet the task.

When ``J_n qd = Xd_n`` has no solution inside the bounds, the controller keeps the end-effector's
direction and scales its speed::

    s* = max s   s.t.  J_n qd = s Xd_n,  lb <= qd <= ub,  G qd <= h,  0 <= s <= 1

a linear programme in ``(qd, s)``, solved with HiGHS (``scipy.optimize.linprog``). The QP is then
solved again with ``b = s* Xd_n``: the lexicographic answer "first the largest speed, then the
smallest cost (3)". At ``s*`` the feasible set is often a single point (every joint at a bound);
when the QP cannot converge on so thin a set, the LP's own vertex is that answer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from .formulation import QuadraticProgram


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
