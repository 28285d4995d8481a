"""What a user would write by hand instead of ``Controller.solve``: the baselines of the step times.

* :func:`qpsolvers_step`: cost (3) written out with numpy and handed to ``qpsolvers.solve_qp`` on
  every step (a new solver set-up each call, no warm start: that is what ``solve_qp`` does), with
  tolerances equivalent to :class:`~qpredund.solvers.base.SolverSettings` (see
  :func:`qpsolvers_settings`). P and A are passed as CSC matrices, as qpsolvers' own warning asks
  for OSQP; ProxQP's dense backend gets numpy arrays.
* :func:`numpy_eq21_step`: Eq. (21) of the paper typed in as printed, with ``np.linalg.inv``::

      qd = J+ Xd_n + (I - J+ J_n) Sigma1^-1 Sigma2^,  J+ = W^-1 J_n' (J_n W^-1 J_n')^-1,  W = Sigma1^
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from ..solvers.base import SolverSettings
from .sequences import Raw

#: qpsolvers' name of each qpredund solver.
QPSOLVERS_NAME = {"osqp": "osqp", "proxsuite": "proxqp"}


#: The hand-written OSQP call's tolerance and iteration limit: the accuracy of the controller's
#: answers (exact on their active set, qpredund/solvers/polish.py), which its own OSQP reaches at
#: a looser tolerance (``SolverSettings.osqp_eps``) because the polish finishes the iterate.
BASELINE_OSQP_EPS = 1e-8
BASELINE_OSQP_MAX_ITER = 20_000


def qpsolvers_settings(solver: str, settings: SolverSettings | None = None) -> dict[str, Any]:
    """Keyword arguments of ``qpsolvers.solve_qp`` for an answer as accurate as the controller's.

    OSQP: ``eps_abs = eps_rel = 1e-8`` (:data:`BASELINE_OSQP_EPS`), polishing with the
    controller's refinement steps, 20000 iterations, the controller's infeasibility tolerances.
    ProxQP: ``eps_abs`` as the controller's (1e-8), ``eps_rel = 0``, the same iteration limit.
    """
    s = settings or SolverSettings()
    if solver == "osqp":
        return {"eps_abs": BASELINE_OSQP_EPS, "eps_rel": BASELINE_OSQP_EPS,
                "polishing": s.osqp_polish, "polish_refine_iter": s.osqp_polish_refine_iter,
                "max_iter": BASELINE_OSQP_MAX_ITER,
                "eps_prim_inf": 1e-7, "eps_dual_inf": 1e-7, "verbose": False,
                "raise_error": False}
    if solver == "proxsuite":
        return {"eps_abs": s.proxsuite_eps, "eps_rel": 0.0, "max_iter": s.proxsuite_max_iter,
                "verbose": False}
    raise ValueError(f"solver: unknown {solver!r}")


def cost_matrices(raw: Raw) -> tuple[np.ndarray, np.ndarray]:
    """``P = Sigma1^``, ``q = -Sigma2^`` written out as a user would (Eqs. (9), (15))."""
    n = raw.ee_jacobian.shape[1]
    P = np.zeros((n, n))
    q = np.zeros(n)
    for J, xd, k in zip(raw.jacobians, raw.velocities, raw.weights):
        P += 2.0 * k * J.T @ J
        q -= 2.0 * k * J.T @ xd
    P += 2.0 * raw.ee_weight * raw.ee_jacobian.T @ raw.ee_jacobian
    q -= 2.0 * raw.ee_weight * raw.ee_jacobian.T @ raw.ee_velocity
    return P, q


def qpsolvers_step(raw: Raw, solver: str, options: dict[str, Any]) -> np.ndarray | None:
    """One control step by hand: cost (3) with numpy, then ``qpsolvers.solve_qp``."""
    import qpsolvers

    P, q = cost_matrices(raw)
    if solver == "osqp":
        return qpsolvers.solve_qp(sp.csc_matrix(P), q, A=sp.csc_matrix(raw.ee_jacobian),
                                  b=raw.ee_velocity, lb=raw.lb, ub=raw.ub, solver="osqp", **options)
    return qpsolvers.solve_qp(P, q, A=raw.ee_jacobian, b=raw.ee_velocity, lb=raw.lb, ub=raw.ub,
                              solver=QPSOLVERS_NAME[solver], **options)


def numpy_eq21_step(raw: Raw) -> np.ndarray:
    """Eq. (21) as printed, with ``np.linalg.inv`` (module docstring)."""
    n = raw.ee_jacobian.shape[1]
    Jn, xdn, kn = raw.ee_jacobian, raw.ee_velocity, raw.ee_weight
    sigma1 = np.zeros((n, n))
    sigma2 = np.zeros(n)
    for J, xd, k in zip(raw.jacobians, raw.velocities, raw.weights):
        sigma1 += 2.0 * k * J.T @ J
        sigma2 += 2.0 * k * J.T @ xd
    sigma1_hat = sigma1 + 2.0 * kn * Jn.T @ Jn
    sigma2_hat = sigma2 + 2.0 * kn * Jn.T @ xdn
    W_inv = np.linalg.inv(sigma1_hat)
    J_plus = W_inv @ Jn.T @ np.linalg.inv(Jn @ W_inv @ Jn.T)
    return J_plus @ xdn + (np.eye(n) - J_plus @ Jn) @ W_inv @ sigma2_hat
