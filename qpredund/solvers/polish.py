"""Exact answers from every solver: a KKT solve on the active set an answer suggests, and a dual
active-set iteration from there when that guess is wrong.

OSQP (ADMM) and ProxQP (proximal augmented Lagrangian) stop at an iterate within their tolerances
of the optimum of ``min 1/2 x'Px + q'x  s.t.  A x = b,  lb <= x <= ub,  G x <= h``, and on the
controller's QP those tolerances are loose where it matters: they are relative to the gradient,
which the task-scale penalty makes ~1e4 times cost (3)'s, so along a nearly flat direction of
``Sigma1^`` the iterate can be far off (0.12 rad/s on a UR5's wrist), and ADMM stalls at its
iteration limit on thin feasible sets. An active-set method (DAQP) ends on the exact solution of
its final active set. With ``P`` positive definite (the controller's QP always is:
:func:`~qpredund.formulation.scaled_task_program`), the optimum is the solution of one linear
system once its active set ``W`` is known::

    [ P   N' ] [ x ]   [ -q ]        N = [A; C_W],  e = [b; d_W]
    [ N   0  ] [ y ] = [  e ]        (C_W x <= d_W the bounds and rows of W)

certified by the KKT conditions: ``x`` within every bound and row (to :data:`FEASIBILITY_NOISE`
of the size of each row's terms), every multiplier of ``W`` (the entries of ``y`` after the
equality rows) ``>= 0`` and the system solved (the Lagrangian's gradient within
:data:`STATIONARITY_NOISE` of its terms). :func:`polish`:

1. takes as ``W`` the bounds and rows within :data:`ACTIVE_GUESS` of the iterate, solves, and
   returns the answer if it is certified (the usual case: the iterate had the right active set);
2. otherwise (a wrong or degenerate guess: a row that does not push back, one that was missed, or
   more binding rows than free variables) keeps an independent subset of the guess, drops the
   rows whose multiplier is negative and then, while a bound or row is violated, adds the most
   violated one by the dual active-set method of Goldfarb and Idnani (1983): the multiplier ``t``
   of the added row ``c_p`` grows along ``[P N'; N 0] [z; r] = [-c_p; 0]`` (``x + t z``,
   ``y + t r``), and a working row whose multiplier reaches 0 first leaves. Every iterate is the
   optimum of the QP on its working set (dual feasible) and the dual objective grows at every
   step, so no working set repeats: it ends with the optimum or with a certificate of
   infeasibility (a violated row that is a combination of the working rows, none of whose
   multipliers can give way).

Without an iterate (``x = None``) step 2 starts cold, from the equality-constrained optimum: that
is how every infeasibility verdict, DAQP's included, is checked (:func:`finish`,
:class:`Polished`). Each working set's system is solved by the null-space method (a QR
factorisation of ``N'``, Cholesky of the reduced Hessian): no explicit inverse, and the rows met
to rounding however nearly dependent they are.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from ..arrays import FloatArray
from ..errors import QpredundError
from ..formulation import ScaledTaskProgram
from ..qp import DenseQP, column_scaled
from .base import QPSolver, SolverOutcome, SolverOutput

#: A bound or row within this distance of the iterate (relative to the size of its terms:
#: :func:`_violation`) is guessed active.
ACTIVE_GUESS = 1e-6
#: How far a certified optimum may exceed a bound or row, or miss an equality row, relative to
#: the size of its terms (:func:`_violation`). Tight: on a thin feasible set (the task scale boxed
#: within 1e-12 by a blocked task) the optimum jumps with ``s`` (0.08 rad/s for 1e-9 of ``s`` on a
#: stuck UR5, docs/one-qp.md), and 1e-9 let it jump.
FEASIBILITY_NOISE = 1e-12
#: A working multiplier below ``-MULTIPLIER_NOISE`` times the gradient's scale
#: (``max(1, |q|, |P x|)``) is negative: its row leaves the working set.
MULTIPLIER_NOISE = 1e-9
#: The largest gradient of the Lagrangian at a certified optimum, relative to the gradient's scale
#: (the linear algebra held; a solve gives ~1e-16).
STATIONARITY_NOISE = 1e-10
#: A row (of unit norm) nearer than this to the span of the working rows depends on them.
DEPENDENCE = 1e-8
#: A dependent row violated by no more than this (relative: :func:`_violation`) is missed by
#: rounding, not by an inconsistency: on a degenerate feasible set (duplicate rows, a feasible set
#: without interior) a certified optimum may miss such a row by this much.
DEPENDENT_NOISE = 1e-9
#: Bounds this close (absolute + relative) fix their variable: one equality row.
FIXED = 1e-12


@dataclass(frozen=True)
class Finish:
    """What :func:`polish` found.

    Attributes:
        x: the certified optimum (bounds clipped onto exactly), or ``None``.
        infeasible: the dual active-set method proved that no ``x`` meets the constraints
            (``x`` is then ``None``).
        changes: working-set changes after the guess (0: the guess was right).
        detail: what happened, in words (for the controller's message).
    """

    x: FloatArray | None
    infeasible: bool
    changes: int
    detail: str


def _violation(C: FloatArray, d: FloatArray, x: FloatArray) -> FloatArray:
    """``(C x - d) / (max(|c|, |d|) + |c|'|x|)`` per row ``c`` (> 0: violated; ``|c|`` the
    2-norm in the max, the elementwise absolute value in the product): the violation relative to
    the size of the row's terms, the same for any positive multiple of a row and for rounding in
    ``C x`` at any scale."""
    sizes = np.maximum(np.linalg.norm(C, axis=1), np.abs(d)) + np.abs(C) @ np.abs(x)
    sizes[sizes == 0.0] = 1.0
    return (C @ x - d) / sizes


class _Constraints:
    """The QP's constraints as equality rows ``E x = e`` and inequality rows ``C x <= d``, all of
    unit norm.

    Bounds become rows ``+-e_j`` (two equal finite bounds one equality row), finite rows of ``G``
    are normalised, rows with ``h = +inf`` and zero rows with ``h >= 0`` are left out (a zero row
    with ``h < 0`` makes the QP infeasible: :attr:`contradiction`). ``variable`` is the variable of
    a bound row (-1 for a row of ``G``): of its two bounds only one can be active.
    """

    def __init__(self, qp: DenseQP) -> None:
        n = qp.n
        lb, ub = qp.lb, qp.ub
        finite_lb, finite_ub = np.isfinite(lb), np.isfinite(ub)
        fixed = finite_lb & finite_ub & (ub - lb <= FIXED * (1.0 + np.abs(ub)))
        upper = np.flatnonzero(finite_ub & ~fixed)
        lower = np.flatnonzero(finite_lb & ~fixed)
        fixed_index = np.flatnonzero(fixed)
        self.contradiction = False
        if qp.n_in:
            finite = np.isfinite(qp.h)
            norms = np.linalg.norm(qp.G, axis=1)
            live = finite & (norms > 0.0)
            self.contradiction = bool(np.any(finite & (norms == 0.0) & (qp.h < 0.0)))
            rows, bounds = qp.G[live] / norms[live, None], qp.h[live] / norms[live]
        else:
            rows, bounds = np.zeros((0, n)), np.zeros(0)
        norms = np.linalg.norm(qp.A, axis=1)
        norms[norms == 0.0] = 1.0
        identity = np.eye(n)
        self.E = np.concatenate([qp.A / norms[:, None], identity[fixed_index]])
        self.e = np.concatenate([qp.b / norms, 0.5 * (lb[fixed_index] + ub[fixed_index])])
        self.C = np.concatenate([identity[upper], -identity[lower], rows])
        self.d = np.concatenate([ub[upper], -lb[lower], bounds])
        self.variable = np.concatenate([upper, lower, np.full(rows.shape[0], -1)])

    def guess(self, x: FloatArray) -> list[int]:
        """The rows within :data:`ACTIVE_GUESS` of ``x`` (or beyond), the nearest first, at most
        one bound per variable."""
        slack = -_violation(self.C, self.d, x)
        near = np.flatnonzero(slack <= ACTIVE_GUESS)
        near = near[np.argsort(slack[near], kind="stable")]
        guess, taken = [], set()
        for i in near.tolist():
            j = int(self.variable[i])
            if j < 0 or j not in taken:
                guess.append(i)
                taken.add(j)
        return guess


class _Failed(QpredundError):
    """A singular or non-finite KKT system: the polish gives up (the iterate stands)."""


class _Kkt:
    """``[P N'; N 0]`` of one working set, solved by the null-space method: ``N' = [Q1 Z] [R; 0]``
    (a QR factorisation), the reduced Hessian ``Z'PZ`` by Cholesky. Backward stable in the rows
    (``N x = e`` to rounding however nearly dependent they are: a degenerate vertex), and the
    multipliers from a triangular solve."""

    def __init__(self, P: FloatArray, N: FloatArray) -> None:
        n, m = P.shape[0], N.shape[0]
        if m > n:
            raise _Failed(f"{m} working rows on {n} variables")
        self.P, self.n, self.m = P, n, m
        if m:
            Q, R = scipy.linalg.qr(N.T, check_finite=False)
            self.Q1, self.R, Z = Q[:, :m], R[:m, :m], Q[:, m:]
            pivots = np.abs(np.diag(self.R))
            if pivots.min() <= 1e-14 * max(1.0, float(pivots.max())):
                raise _Failed("dependent working rows")
        else:
            self.Q1, self.R, Z = np.zeros((n, 0)), np.zeros((0, 0)), np.eye(n)
        self.Z = Z
        try:
            self.cholesky = (scipy.linalg.cho_factor(Z.T @ P @ Z, check_finite=False)
                             if Z.shape[1] else None)
        except np.linalg.LinAlgError as exc:
            raise _Failed(f"reduced Hessian not positive definite ({exc})") from None

    def solve(self, rhs: FloatArray) -> FloatArray:
        """``[x; y]`` with ``P x + N'y = a``, ``N x = b`` for ``rhs = [a; b]``."""
        a, b = rhs[:self.n], rhs[self.n:]
        x = (self.Q1 @ scipy.linalg.solve_triangular(self.R, b, trans="T", check_finite=False)
             if self.m else np.zeros(self.n))
        if self.cholesky is not None:
            x += self.Z @ scipy.linalg.cho_solve(self.cholesky, self.Z.T @ (a - self.P @ x),
                                                 check_finite=False)
        y = (scipy.linalg.solve_triangular(self.R, self.Q1.T @ (a - self.P @ x),
                                           check_finite=False) if self.m else np.zeros(0))
        solution = np.concatenate([x, y])
        if not np.isfinite(solution).all():
            raise _Failed("non-finite KKT solution")
        return solution


def _gradient_scale(qp: DenseQP, x: FloatArray) -> float:
    return max(1.0, float(np.max(np.abs(qp.q), initial=0.0)),
               float(np.max(np.abs(qp.P @ x), initial=0.0)))


def polish(qp: DenseQP, x: FloatArray | None, *, max_changes: int | None = None) -> Finish:
    """The exact optimum of ``qp`` from the approximate answer ``x`` (module docstring).

    ``x``: the iterate whose active set is the guess; ``None`` (or a non-finite ``x``) starts
    from the equality-constrained optimum. ``max_changes``: the most working-set changes before
    giving up (default ``4 (2n + n_in) + 10``: a cold start took at most 15 on the fuzzed
    constraint problems, docs/one-qp.md). ``P`` must be positive definite.
    """
    if x is not None and (x.shape != (qp.n,) or not np.isfinite(x).all()):
        x = None
    if x is not None:
        try:
            found = _guessed(qp, x)
        except _Failed:
            found = None
        if found is not None:
            return found
    rows = _Constraints(qp)
    if rows.contradiction:
        return Finish(None, True, 0, "a zero row with a negative bound excludes every point")
    limit = max_changes if max_changes is not None else 4 * (2 * qp.n + qp.n_in) + 10
    # Equality rows that depend on the others are left out (and checked at the end).
    equality = _independent(np.zeros((0, qp.n)), rows.E)
    E, e = rows.E[equality], rows.e[equality]
    guess: list[int] = []
    if x is not None and rows.C.shape[0]:
        guess = rows.guess(x)
        guess = [guess[i] for i in _independent(E, rows.C[guess])]
    try:
        return _iterate(qp, rows, E, e, guess, limit)
    except _Failed as exc:
        return Finish(None, False, 0, f"active-set polish: {exc}")


def _guessed(qp: DenseQP, x: FloatArray) -> Finish | None:
    """Step 1 of the module docstring: the KKT solve on the active set guessed from ``x``, if it
    certifies itself; ``None`` otherwise."""
    n = qp.n
    lb, ub = qp.lb, qp.ub
    identity = np.eye(n)
    bounds = np.concatenate([identity, -identity])
    limits = np.concatenate([ub, -lb])
    finite = np.isfinite(limits)                # an infinite bound is no row
    C, d = bounds[finite], limits[finite]
    if qp.n_in:
        live = np.isfinite(qp.h)
        C, d = np.concatenate([C, qp.G[live]]), np.concatenate([d, qp.h[live]])
    violation = _violation(C, d, x)
    active = np.flatnonzero(violation >= -ACTIVE_GUESS)
    N = np.concatenate([qp.A, C[active]])
    kkt = _Kkt(qp.P, N)
    solution = kkt.solve(np.concatenate([-qp.q, qp.b, d[active]]))
    polished, multipliers = solution[:n], solution[n:]
    scale = _gradient_scale(qp, polished)
    if (multipliers[qp.n_eq:] < -MULTIPLIER_NOISE * scale).any():
        return None                          # a guessed row pulls: it is not active
    if (_violation(C, d, polished) > FEASIBILITY_NOISE).any():
        return None                          # a row was missed
    if qp.n_eq and (np.abs(_violation(qp.A, qp.b, polished)) > FEASIBILITY_NOISE).any():
        return None
    if not _stationary(qp, polished, N, multipliers):
        return None                          # the system was not solved
    return Finish(np.clip(polished, lb, ub), False, 0, "its active set certified optimal")


def _stationary(qp: DenseQP, x: FloatArray, N: FloatArray, y: FloatArray) -> bool:
    """Whether ``P x + q + N'y = 0`` to :data:`STATIONARITY_NOISE` of the size of its terms
    (``max(1, |P x|, |q|, |N|'|y|)``: a backward error, which huge multipliers of a nearly
    degenerate vertex do not inflate)."""
    gradient = qp.P @ x + qp.q
    size = max(1.0, float(np.max(np.abs(gradient), initial=0.0)), _gradient_scale(qp, x),
               float(np.max(np.abs(N.T) @ np.abs(y), initial=0.0)))
    return float(np.max(np.abs(gradient + N.T @ y), initial=0.0)) <= STATIONARITY_NOISE * size


def _independent(fixed: FloatArray, candidates: FloatArray) -> list[int]:
    """The indices of a subset of ``candidates``' rows, taken in order, that is linearly
    independent together with the rows of ``fixed`` (themselves independent): each kept when its
    distance from the span of the rows before it (``fixed``'s first) exceeds :data:`DEPENDENCE`
    (the rows have unit norm)."""
    k = candidates.shape[0]
    stacked = np.concatenate([fixed, candidates])
    if 0 < stacked.shape[0] <= stacked.shape[1]:
        # |R_ii| of the QR of the rows (as columns) is each one's distance from those before it.
        pivots = np.abs(np.diag(np.linalg.qr(stacked.T, mode="r")))
        if pivots.min() > DEPENDENCE:
            return list(range(k))
    # A dependent row: one at a time (an unpivoted QR past a zero pivot measures against an
    # arbitrary extra direction), by Gram-Schmidt twice over.
    basis = np.linalg.qr(fixed.T)[0].T if fixed.shape[0] else np.zeros((0, stacked.shape[1]))
    kept = []
    for i in range(k):
        residual = candidates[i] - basis.T @ (basis @ candidates[i])
        residual -= basis.T @ (basis @ residual)
        distance = float(np.linalg.norm(residual))
        if distance > DEPENDENCE:
            kept.append(i)
            basis = np.vstack([basis, residual / distance])
    return kept


def _dependent(N: FloatArray, row: FloatArray) -> bool:
    """Whether the unit ``row`` lies in the span of ``N``'s rows (to :data:`DEPENDENCE`)."""
    if not N.shape[0]:
        return False
    coefficients, *_ = np.linalg.lstsq(N.T, row, rcond=None)
    return float(np.linalg.norm(N.T @ coefficients - row)) <= DEPENDENCE


def _working_set(qp: DenseQP, rows: _Constraints, E: FloatArray, e: FloatArray,
                 working: list[int]) -> tuple[_Kkt, FloatArray, FloatArray]:
    """``(kkt, x, y)``: the optimum of ``qp`` with the working rows held as equalities, and its
    multipliers (the equality rows' first)."""
    N = np.concatenate([E, rows.C[working]])
    kkt = _Kkt(qp.P, N)
    solution = kkt.solve(np.concatenate([-qp.q, e, rows.d[working]]))
    return kkt, solution[:qp.n], solution[qp.n:]


def _iterate(qp: DenseQP, rows: _Constraints, E: FloatArray, e: FloatArray,
             working: list[int], limit: int) -> Finish:
    """Step 2 of the module docstring, from the (independent) working set ``working``."""
    n, m_eq = qp.n, E.shape[0]
    changes = 0
    tolerated: list[int] = []   # dependent rows missed by rounding only (DEPENDENT_NOISE)
    kkt, x, y = _working_set(qp, rows, E, e, working)
    while True:
        # Dual feasibility: the most negative working multiplier leaves until none is negative.
        scale = _gradient_scale(qp, x)
        while working and float(np.min(y[m_eq:])) < -MULTIPLIER_NOISE * scale:
            working.pop(int(np.argmin(y[m_eq:])))
            changes += 1
            if changes > limit:
                return Finish(None, False, changes, "active-set polish: iteration limit")
            kkt, x, y = _working_set(qp, rows, E, e, working)
            scale = _gradient_scale(qp, x)
        # Primal feasibility: the most violated row outside the working set.
        violation = _violation(rows.C, rows.d, x)
        if (violation[tolerated] > DEPENDENT_NOISE).any():
            return Finish(None, False, changes, "active-set polish: a dependent row drifted")
        violation[working + tolerated] = -np.inf
        p = int(np.argmax(violation)) if violation.size else -1
        if p < 0 or violation[p] <= FEASIBILITY_NOISE:
            return _certified(qp, rows, x, np.concatenate([E, rows.C[working]]), y, changes)
        # Add p (Goldfarb-Idnani): grow its multiplier; a working row whose multiplier reaches 0
        # on the way leaves (a partial step), until p is active (a full step).
        c_p = rows.C[p]
        N = np.concatenate([E, rows.C[working]])
        if violation[p] <= DEPENDENT_NOISE and _dependent(N, c_p):
            tolerated.append(p)     # a combination of the working rows, missed by rounding
            continue
        while True:
            changes += 1
            if changes > limit:
                return Finish(None, False, changes, "active-set polish: iteration limit")
            N = np.concatenate([E, rows.C[working]])
            direction = kkt.solve(np.concatenate([-c_p, np.zeros(N.shape[0])]))
            z, r = direction[:n], direction[n:]
            curvature = float(-(c_p @ z))                      # z'Pz >= 0
            full = (np.inf if curvature <= 0.0 or _dependent(N, c_p)
                    else float(c_p @ x - rows.d[p]) / curvature)
            r_in = r[m_eq:]
            blocking = np.flatnonzero(r_in < 0.0)
            partial, leaving = np.inf, -1
            if blocking.size:
                ratios = y[m_eq:][blocking] / -r_in[blocking]
                at = int(np.argmin(ratios))
                partial, leaving = max(float(ratios[at]), 0.0), int(blocking[at])
            if not np.isfinite(full) and not np.isfinite(partial):
                if _violation(rows.C[p:p + 1], rows.d[p:p + 1], x)[0] <= DEPENDENT_NOISE:
                    # Missed by rounding only: this working set's optimum, without p's pull.
                    tolerated.append(p)
                    kkt, x, y = _working_set(qp, rows, E, e, working)
                    break
                return Finish(None, True, changes,
                              "active-set polish: no point meets the constraints (a violated row "
                              "is a combination of the binding ones)")
            step = min(full, partial)
            x = x + step * z
            y = y + step * r
            if partial < full:
                del working[leaving]
                y = np.delete(y, m_eq + leaving)
                kkt = _Kkt(qp.P, np.concatenate([E, rows.C[working]]))
                continue
            working.append(p)
            kkt, x, y = _working_set(qp, rows, E, e, working)   # afresh: no drift from the steps
            break


def _certified(qp: DenseQP, rows: _Constraints, x: FloatArray, N: FloatArray, y: FloatArray,
               changes: int) -> Finish:
    """``x`` clipped onto the bounds, if the system was solved (the Lagrangian's gradient within
    :data:`STATIONARITY_NOISE` ``scale``) and ``x`` meets every equality row, those left out as
    dependent included."""
    if not _stationary(qp, x, N, y):
        return Finish(None, False, changes, "active-set polish: the KKT solve lost accuracy")
    if rows.E.shape[0] and (np.abs(_violation(rows.E, rows.e, x)) > FEASIBILITY_NOISE).any():
        return Finish(None, False, changes, "active-set polish: inconsistent equality rows")
    detail = ("its active set certified optimal" if not changes
              else f"optimal after {changes} active-set change(s) from its active set")
    return Finish(np.clip(x, qp.lb, qp.ub), False, changes, detail)


def _within(qp: DenseQP, x: FloatArray) -> bool:
    """Whether ``x`` meets every bound and row to :data:`FEASIBILITY_NOISE` (:func:`_violation`):
    an active-set solver's answer does to rounding, except where its primal tolerance let it
    exceed a row of a thin feasible set (DAQP, 1e-9: one step of a stuck UR5, the row exceeded by
    3.1e-10 relative, ``s`` 3.1e-10 instead of 2e-13, ``qd`` 0.046 rad/s off). Only the bounds and
    rows ``x`` exceeds at all are measured (the usual answer exceeds none)."""
    over = np.flatnonzero((x > qp.ub) | (x < qp.lb))
    if over.size:
        bound = np.where(x[over] > qp.ub[over], qp.ub[over], qp.lb[over])
        if (np.abs(x[over] - bound) > FEASIBILITY_NOISE * (np.maximum(1.0, np.abs(bound))
                                                            + np.abs(x[over]))).any():
            return False
    if not qp.n_in:
        return True
    rows = np.flatnonzero(qp.G @ x > qp.h)
    return not rows.size or bool(_violation(qp.G[rows], qp.h[rows], x).max() <= FEASIBILITY_NOISE)


def finish(qp: DenseQP, output: SolverOutput, *, exact: bool = False) -> SolverOutput:
    """A backend's ``output`` made exact by :func:`polish`.

    An iterative backend's solved iterate, or one at the iteration limit, is the guess. Any
    backend's infeasibility verdict, and a failure without an iterate, is checked by the
    active-set method from cold, whose verdict is a certificate: ProxQP declares some feasible
    problems infeasible, and so does DAQP (primal tolerance 1e-9) on degenerate ones that need a
    large acceleration relaxation (29 fuzzed constraint problems, all feasible by HiGHS; the
    cold polish answers them: docs/one-qp.md). An ``exact`` backend's solved answer stands as
    it is where it meets every row to :data:`FEASIBILITY_NOISE` (:func:`_within`), and is the
    guess where it does not. When the polish fails too, a solved iterate stands as the backend gave it (the
    controller's checks decide), and any other output as it was.
    """
    if exact and output.outcome is SolverOutcome.SOLVED and output.x is not None and _within(
            qp, output.x):
        return output
    start = None if output.outcome is SolverOutcome.INFEASIBLE else output.x
    found = polish(qp, start)
    if found.x is not None:
        source = "its iterate" if start is not None else "the equality-constrained optimum"
        detail = found.detail.replace("its active set", f"the active set of {source}")
        return SolverOutput(found.x, SolverOutcome.SOLVED, output.iterations,
                            f"{output.detail}; {detail}")
    if found.infeasible:
        return SolverOutput(None, SolverOutcome.INFEASIBLE, output.iterations,
                            f"{output.detail}; {found.detail}")
    if output.outcome is SolverOutcome.SOLVED:
        return replace(output, detail=f"{output.detail} (unpolished: {found.detail})")
    return replace(output, x=None, detail=f"{output.detail}; {found.detail}")


class Polished:
    """A backend whose every answer goes through :func:`finish`: an iterative one's (OSQP, ProxQP)
    is finished on the active set of its iterate, an active-set one's (DAQP) only where it gave no
    answer. Every answer is the exact optimum of a certified active set, and every infeasibility
    verdict a certificate.

    A :class:`~qpredund.formulation.ScaledTaskProgram` is finished in ``(qd, s / c[, sigma / c])``
    (:meth:`~qpredund.formulation.ScaledTaskProgram.penalty_normalisation`, as DAQP solves it):
    posed in ``s``, the penalty's curvature (~1e4 cost units) against a floored direction of
    ``Sigma1^`` (1e-6 of the largest eigenvalue) left OSQP's finished answer on a random singular
    problem 1.2e-6 relative off the minimum-norm optimum; scaled, to rounding."""

    exact = True

    def __init__(self, backend: QPSolver) -> None:
        self.backend = backend
        self.name = backend.name
        self.warm_starts = backend.warm_starts

    def solve(self, qp: DenseQP) -> SolverOutput:
        output = self.backend.solve(qp)
        if (self.backend.exact and output.outcome is SolverOutcome.SOLVED
                and output.x is not None and _within(qp, output.x)):
            return output
        if not isinstance(qp, ScaledTaskProgram):
            return finish(qp, output, exact=self.backend.exact)
        d = qp.penalty_normalisation()
        start = None if output.x is None else output.x / d
        found = finish(column_scaled(qp, d), replace(output, x=start), exact=self.backend.exact)
        return found if found.x is None else replace(found, x=found.x * d)

    def reset(self) -> None:
        self.backend.reset()

    def clear_warm_start(self) -> None:
        self.backend.clear_warm_start()


#: A bound or row within this distance of a point (relative to its terms: :func:`_violation`)
#: counts as binding for :func:`can_increase`: a row that still admits so little does not
#: matter to the task scale.
BINDING = 1e-7
#: The least length of a feasible direction that increases the entry, for :func:`can_increase`.
CONE_NOISE = 1e-8


def can_increase(qp: DenseQP, x: FloatArray, index: int, fixed: tuple[int, ...] = ()) -> bool:
    """Whether some direction ``d`` from the feasible point ``x`` keeps ``A x = b`` and the
    bounds and rows binding at ``x`` (within :data:`BINDING`), leaves the ``fixed`` entries
    alone, and increases ``x[index]``: whether ``x[index]`` is less than the largest value
    feasible with the fixed entries held (locally a polyhedron is its cone of feasible
    directions).

    On the null space ``Z`` of ``[A; e_fixed]`` (``d = Z u``) with the binding rows' normals
    ``c_k`` as the rows of ``M = C_b Z``, the feasible directions are the polar cone
    ``{u : M u <= 0}``, and the projection ``u*`` of ``t = Z'e_index / |Z'e_index|`` onto it
    (Moreau: ``t = u* + `` its projection onto the cone of the normals) is nonzero exactly when
    such a direction exists (``t'u* = |u*|^2``; Farkas' lemma). ``u*`` is the optimum of a QP with
    an identity Hessian, solved by :func:`polish` from cold; nonzero means longer than
    :data:`CONE_NOISE`.
    """
    n = qp.n
    identity = np.eye(n)
    C = np.concatenate([identity, -identity])
    d = np.concatenate([qp.ub, -qp.lb])
    finite = np.isfinite(d)
    C, d = C[finite], d[finite]
    if qp.n_in:
        live = np.isfinite(qp.h)
        C, d = np.concatenate([C, qp.G[live]]), np.concatenate([d, qp.h[live]])
    binding = C[_violation(C, d, x) >= -BINDING]
    upward = binding[binding[:, index] > 0.0]
    if (~np.delete(upward, index, axis=1).any(axis=1)).any():
        return False                  # a binding row bounds x[index] alone from above
    E = np.concatenate([qp.A, identity[list(fixed)]])
    if E.shape[0]:
        q, r = np.linalg.qr(E.T, mode="complete")
        pivots = np.abs(np.diag(r))
        Z = q[:, int(np.sum(pivots > DEPENDENCE * max(1.0, float(pivots.max(initial=0.0))))):]
    else:
        Z = identity
    target = Z[index]
    size = float(np.linalg.norm(target))
    if size <= CONE_NOISE:
        return False                  # x[index] is fixed by the equality rows
    normals = binding @ Z
    norms = np.linalg.norm(normals, axis=1)
    keep = norms > DEPENDENCE
    if not keep.any():
        return True
    r_size = Z.shape[1]
    polar = DenseQP(P=np.eye(r_size), q=-target / size, A=np.zeros((0, r_size)), b=np.zeros(0),
                    lb=np.full(r_size, -np.inf), ub=np.full(r_size, np.inf),
                    G=normals[keep] / norms[keep, None], h=np.zeros(int(keep.sum())))
    found = polish(polar, None)
    return found.x is not None and float(np.linalg.norm(found.x)) > CONE_NOISE
