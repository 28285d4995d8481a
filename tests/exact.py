"""Exact answers of random problems, computed independently of the controller (no task-scale
variable, no penalty, no eigenvalue floor, no polish), and the check every solver's answer is held
to (issue 28's "Done when").

* ``lp_scale``: the largest feasible task scale ``s*`` by HiGHS (an LP);
* ``fixed_scale_optimum``: cost (3) minimised on ``J_n qd = s Xd_n`` within the bounds, by DAQP
  called directly on that QP (primal tolerance 1e-12, or 1e-9 for a scale that a thin feasible
  set admits only to rounding);
* ``minimum_norm_optimum``: the least-norm minimiser where ``Sigma1^`` is singular (no bound binds);
* ``assert_exact``: the scale within 1e-5 of ``s*``, the task met at it to 1e-6, and then ``qd``
  within 1e-6 relative of the exact optimum (``s* = 1``, or the minimum-norm one) or, on a scaled
  problem (where ``qd`` itself jumps with ``s`` on a thin feasible set), cost (3) within 1e-6
  relative of the exact optimum at the returned scale.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import null_space
from scipy.optimize import linprog

from qpredund import Problem, formulate, solve

#: The "Done when" tolerances.
SCALE_TOLERANCE = 1e-5
TASK_TOLERANCE = 1e-6
RELATIVE_TOLERANCE = 1e-6


def lp_scale(problem: Problem) -> float:
    """``max s  s.t.  J qd = s Xd, bounds, 0 <= s <= 1`` by HiGHS: the lexicographic first stage."""
    n = problem.dof
    objective = np.zeros(n + 1)
    objective[-1] = -1.0
    out = linprog(objective, A_eq=np.hstack([problem.ee_jacobian, -problem.ee_velocity[:, None]]),
                  b_eq=np.zeros(problem.task_size),
                  bounds=[(lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None)
                          for lo, hi in zip(problem.lower_bounds(), problem.upper_bounds())]
                  + [(0.0, 1.0)], method="highs")
    assert out.status == 0, out.message
    return float(out.x[-1])


def fixed_scale_optimum(problem: Problem, scale: float) -> np.ndarray:
    """``argmin cost (3)  s.t.  J qd = scale Xd, bounds``: DAQP on that QP itself."""
    import daqp

    qp = formulate(problem)
    n, m = problem.dof, problem.task_size
    upper = np.concatenate([problem.upper_bounds(), scale * problem.ee_velocity])
    lower = np.concatenate([problem.lower_bounds(), scale * problem.ee_velocity])
    sense = np.concatenate([np.zeros(n), np.full(m, 5)]).astype(np.int32)
    for tolerance in (1e-12, 1e-9):     # 1e-9: a scale at the edge of a thin feasible set
        x, _, flag, _ = daqp.solve(np.array(qp.P), np.array(qp.q), np.array(problem.ee_jacobian),
                                   upper, lower, sense, eps_prox=0.0, primal_tol=tolerance)
        if flag > 0:
            return np.asarray(x)
    raise AssertionError(f"DAQP: exit flag {flag} at scale {scale!r}")


def minimum_norm_optimum(problem: Problem) -> np.ndarray:
    """The least-norm minimiser of cost (3) on ``J qd = Xd`` (no bound binds): ``qd = x_p + Z y``
    with ``x_p = J+ Xd``, ``Z`` an orthonormal basis of ``null(J)`` and ``y`` the least-norm
    minimiser of the reduced cost, so ``|qd|^2 = |x_p|^2 + |y|^2``."""
    qp = formulate(problem)
    J = problem.ee_jacobian
    particular = np.linalg.pinv(J) @ problem.ee_velocity
    Z = null_space(J)
    values, vectors = np.linalg.eigh(Z.T @ qp.P @ Z)
    keep = values > 1e-9 * np.max(np.linalg.eigvalsh(qp.P))   # flat directions: y has no part there
    gradient = vectors.T @ (Z.T @ (qp.P @ particular + qp.q))
    y = -vectors[:, keep] @ (gradient[keep] / values[keep])
    return particular + Z @ y


def relative(a: np.ndarray, b: np.ndarray) -> float:
    """``max|a - b| / max(1, max|b|)``."""
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def assert_exact(problem: Problem, qdot: np.ndarray | None, task_scale: float, *,
                 singular: bool = False, label: str = "") -> None:
    """The answer ``(qdot, task_scale)`` is the exact lexicographic optimum (module docstring).
    ``singular``: ``Sigma1^`` is singular and no bound binds (the minimum-norm optimum)."""
    assert qdot is not None, label
    qdot = np.asarray(qdot, dtype=np.float64)
    bounded = np.isfinite(problem.lower_bounds()).any() or np.isfinite(problem.upper_bounds()).any()
    expected_scale = lp_scale(problem) if bounded else 1.0
    assert abs(task_scale - expected_scale) <= SCALE_TOLERANCE, (label, task_scale, expected_scale)
    assert (qdot >= problem.lower_bounds() - 1e-9).all(), label
    assert (qdot <= problem.upper_bounds() + 1e-9).all(), label
    residual = problem.ee_jacobian @ qdot - task_scale * problem.ee_velocity
    assert np.linalg.norm(residual) <= TASK_TOLERANCE * max(
        1.0, float(np.linalg.norm(problem.ee_velocity))), (label, residual)
    if singular:
        expected = minimum_norm_optimum(problem)
        assert relative(qdot, expected) <= RELATIVE_TOLERANCE, (label, relative(qdot, expected))
        return
    if expected_scale >= 1.0:
        expected = (fixed_scale_optimum(problem, 1.0) if bounded
                    else solve(problem, "closed-form").qdot)           # Eq. (21)
        assert relative(qdot, expected) <= RELATIVE_TOLERANCE, (label, relative(qdot, expected))
        return
    reference = problem.reference_cost(fixed_scale_optimum(problem, task_scale))
    cost = problem.reference_cost(qdot)
    assert abs(cost - reference) <= RELATIVE_TOLERANCE * max(1.0, abs(reference)), (
        label, cost, reference)
