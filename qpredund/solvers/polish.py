"""Exact answers from iterative solvers: one KKT solve on the active set they found.

OSQP (ADMM) and ProxQP (proximal augmented Lagrangian) stop at an iterate within their tolerances,
which on the controller's QP (penalty weights ~1e4 cost units on ``s``) can leave ``qd`` a few 1e-7
rad/s inside a binding bound and cost (3) 1e-6 relative above the optimum. An active-set method
(DAQP) ends on the exact solution of its final active set; this does the same for the iterative
ones. With ``C x = d`` the equality rows and the rows and bounds within a small distance of the
iterate, it solves the KKT system::

    [ P  C' ] [ x      ]   [ -q ]
    [ C  0  ] [ lambda ] = [  d ]

and accepts the new ``x`` only as a certificate: ``C x = d`` holds (the guessed rows are
independent), every inequality multiplier is ``>= 0`` (each guessed row really pushes back), and
``x`` is within every bound and row. For a convex QP those are the KKT conditions, so the accepted
``x`` is the optimum; anything else (a wrong guess, a singular system) returns ``None`` and the
iterate stands as it was.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

from ..arrays import FloatArray
from ..qp import DenseQP

#: A bound or row within this distance (absolute + relative to its value) of the iterate is
#: guessed active.
ACTIVE_GUESS = 1e-6
#: The polished point must meet its guessed rows and every bound and row to this (absolute +
#: relative), and no multiplier may be below ``-MULTIPLIER_NOISE`` times the gradient's scale.
FEASIBILITY_NOISE = 1e-9
MULTIPLIER_NOISE = 1e-9


def polish(qp: DenseQP, x: FloatArray) -> FloatArray | None:
    """The optimum of ``qp`` on the active set guessed from ``x``, or ``None``: module docstring."""
    n = qp.n
    if x.shape != (n,) or not np.isfinite(x).all():
        return None
    lb, ub = qp.lb, qp.ub
    at_upper = np.isfinite(ub) & (ub - x <= ACTIVE_GUESS * (1.0 + np.abs(ub)))
    at_lower = (np.isfinite(lb) & (x - lb <= ACTIVE_GUESS * (1.0 + np.abs(lb)))) & ~at_upper
    upper, lower = np.flatnonzero(at_upper), np.flatnonzero(at_lower)
    rows = np.zeros(0, dtype=np.intp)
    if qp.n_in:
        finite = np.isfinite(qp.h)
        slack = np.where(finite, qp.h - qp.G @ x, np.inf)
        rows = np.flatnonzero(slack <= ACTIVE_GUESS * np.maximum(1.0, np.abs(np.where(finite, qp.h, 0.0))))
    n_eq, k = qp.n_eq, upper.size + lower.size + rows.size
    C = np.zeros((n_eq + k, n))
    d = np.empty(n_eq + k)
    C[:n_eq], d[:n_eq] = qp.A, qp.b
    i = n_eq
    C[i + np.arange(upper.size), upper] = 1.0
    d[i:i + upper.size] = ub[upper]
    i += upper.size
    C[i + np.arange(lower.size), lower] = -1.0
    d[i:i + lower.size] = -lb[lower]
    i += lower.size
    C[i:] = qp.G[rows]
    d[i:] = qp.h[rows]
    m = n_eq + k
    kkt = np.zeros((n + m, n + m))
    kkt[:n, :n] = qp.P
    kkt[:n, n:] = C.T
    kkt[n:, :n] = C
    rhs = np.concatenate([-qp.q, d])
    # One symmetric equilibration (E K E) (E^-1 y) = E rhs: the task scale's penalty curvature is
    # ~1e4 times cost (3)'s, and unequilibrated the system looked singular to LAPACK's condition
    # estimate on singular arms (floored curvature 1e-6 of the largest), so nothing was polished.
    largest = np.max(np.abs(kkt), axis=1)
    equilibration = 1.0 / np.sqrt(np.where(largest > 0.0, largest, 1.0))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", scipy.linalg.LinAlgWarning)
            solution = equilibration * scipy.linalg.solve(
                kkt * np.outer(equilibration, equilibration), rhs * equilibration,
                assume_a="sym", check_finite=False)
    except (np.linalg.LinAlgError, scipy.linalg.LinAlgWarning, ValueError):
        return None
    polished, multipliers = solution[:n], solution[n:]
    if not np.isfinite(solution).all():
        return None
    if (np.abs(C @ polished - d) > FEASIBILITY_NOISE * (1.0 + np.abs(d))).any():
        return None                         # dependent guessed rows: the system was not solved
    gradient_scale = max(1.0, float(np.max(np.abs(qp.P @ polished + qp.q), initial=0.0)))
    if (multipliers[n_eq:] < -MULTIPLIER_NOISE * gradient_scale).any():
        return None                         # a guessed row pulls: it is not active at the optimum
    tolerance = FEASIBILITY_NOISE * (1.0 + np.abs(polished))
    if ((polished < lb - tolerance) | (polished > ub + tolerance)).any():
        return None
    if not qp.rows_hold(polished, FEASIBILITY_NOISE):
        return None
    return np.clip(polished, lb, ub)
