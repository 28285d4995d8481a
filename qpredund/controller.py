"""The controller: one method (and solver) with a persistent workspace, called once per control step.

``Controller.solve(problem)`` formulates cost (3) (:func:`~qpredund.formulation.formulate`), solves
it with the chosen method, checks the answer and returns a :class:`~qpredund.result.Result`:

* ``qp``: one QP per step in ``(qd, s)`` with DAQP, ProxSuite or OSQP
  (:func:`~qpredund.formulation.scaled_task_program`): the largest feasible end-effector fraction
  ``s``, then the least cost (3). ``s = 1``: status ``ok``; ``s < 1``: status ``scaled`` with
  ``task_scale = s``, or, with ``strict``, status ``infeasible`` and no ``qd``. Only when even rest
  is infeasible within the acceleration limits are they widened, by ``sigma`` (a variable of the
  same QP, reported as ``acceleration_relaxation``). Every solver's answer is the exact optimum
  of a certified active set (OSQP's and ProxQP's iterates finished on theirs, every
  infeasibility verdict checked: :mod:`~qpredund.solvers.polish`), and an answer with ``s < 1``
  that could still grow (the penalty's weight below cost (3)'s slope at the bounded optimum:
  :func:`~qpredund.solvers.polish.can_increase`) is solved again with heavier weights
  (:data:`WEIGHT_STEP`). A hard row that rest violates (a damper
  below ``d_s`` demanding separation) scales its demand with ``s``
  (:func:`~qpredund.formulation.demanding_rows`), so holding still with no approach is always an
  answer; when the rest of the hard rows (impact rows, the velocity/position box) exclude
  holding the end-effector still, status ``infeasible``.

  The shortcut every active-set method starts with, taken before the solver is called: the
  optimum of cost (3) on ``J_n qd = Xd_n`` alone (Eq. (21), one Cholesky factorisation of
  ``Sigma1^``). When it lies within the bounds and every row, and ``Sigma1^`` does not need the
  eigenvalue floor (a cheap certificate, or the eigenvalues when it fails), it *is* the optimum
  of the scaled QP, with ``s = 1`` and ``sigma = 0``: dropping the bounds and rows relaxes the
  convex QP, the relaxation's optimum
  has ``s = 1`` because ``w1`` exceeds the slope of cost (3) at ``s = 1``
  (:func:`~qpredund.formulation.cost_unit`), and an optimum of a relaxation that is feasible for
  the original problem is its optimum. Such an answer has ``Result.shortcut`` set, 0 iterations
  and a message saying so; ``shortcut=False`` always calls the solver.
* the closed forms of :mod:`qpredund.closed_form` (Eq. (21) and the variants of Figs. 3-5), which
  ignore the bounds by construction: joints beyond a bound are listed in ``active_bounds``.

Every returned ``qd`` is finite; a QP ``qd`` is within its bounds (solver noise up to
:data:`BOUND_NOISE` is clipped; more is a solver failure) and meets the task to :data:`TASK_TOLERANCE`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from . import closed_form
from .arrays import FloatArray
from .formulation import QuadraticProgram, ScaledTaskProgram, formulate, scaled_task_program
from .kkt import NotPositiveDefinite, TaskOptimum, floored_hessian, task_optimum
from .problem import Problem
from .qp import DenseQP
from .result import DEFAULT_SOLVER, Method, Result, Solver, Status
from .solvers import QPSolver, SolverOutcome, SolverOutput, SolverSettings, make_solver
from .solvers.polish import can_increase

if TYPE_CHECKING:
    from .step import Step

#: Bound violation (absolute + relative to the bound) treated as solver noise and clipped away.
BOUND_NOISE = 1e-6
#: Largest accepted ``|J_n qd - s Xd_n| / max(1, |Xd_n|)`` of a QP answer.
TASK_TOLERANCE = 1e-5
#: Largest accepted violation of an extra inequality row, relative to ``max(1, |h|)``.
INEQUALITY_TOLERANCE = 1e-6
#: A joint within this (absolute + relative) distance of a bound counts as at the bound.
ACTIVE_TOLERANCE = 1e-6
#: A task scale this close to 1 is the full task (status ``ok``, ``task_scale = 1``).
SCALE_TOLERANCE = 1e-7
#: An acceleration relaxation below this is solver noise and reported as 0.
RELAXATION_NOISE = 1e-9
#: When an answer's task scale ``s < 1`` could still grow (:func:`~.solvers.polish.can_increase`),
#: the task penalty's weights are multiplied by this and the QP solved again, up to this factor.
WEIGHT_STEP = 100.0
MAX_WEIGHT_FACTOR = 1e4
#: The message of an answer of the shortcut (module docstring).
SHORTCUT_MESSAGE = ("no bound or row active: the optimum on the task alone, Eq. (21), is the QP's "
                    "(solver not called)")

_CLOSED_FORMS = {
    Method.CLOSED_FORM: closed_form.weighted_closed_form,
    Method.CLOSED_FORM_PARTICULAR: closed_form.weighted_particular,
    Method.MOORE_PENROSE: closed_form.moore_penrose,
    Method.MOORE_PENROSE_PARTICULAR: closed_form.moore_penrose_particular,
}


@dataclass(frozen=True)
class _Answer:
    qdot: FloatArray | None
    status: Status
    message: str
    task_scale: float
    iterations: int = 0
    relaxation: float = 0.0
    shortcut: bool = False
    #: ``|J_n qd - s Xd_n|`` when already computed (the shortcut's check), else ``None``.
    residual: float | None = None


def relative_difference(a: FloatArray, b: FloatArray) -> float:
    """``max|a - b| / max(1, max|a|)``: the cross-check measure."""
    return float(np.max(np.abs(a - b), initial=0.0) / max(1.0, float(np.max(np.abs(a), initial=0.0))))


class Controller:
    """Solves :class:`~qpredund.Problem` instances with one method; keeps the solver warm.

    Args:
        method: ``"qp"`` (default), ``"closed-form"``, ``"closed-form-particular"``,
            ``"moore-penrose"`` or ``"moore-penrose-particular"`` (or a :class:`Method`).
        solver: ``"daqp"`` (default), ``"proxsuite"`` or ``"osqp"``; used by ``"qp"`` only.
        strict: infeasible bounds give status ``infeasible`` instead of a scaled task.
        cross_check: also evaluate Eq. (21) and report the largest difference.
        settings: solver tolerances.
        shortcut: answer with Eq. (21) without calling the solver when no bound or row is active
            (module docstring); False always calls the solver (tests and benchmarks of the
            solvers themselves).
    """

    def __init__(self, method: Method | str = Method.QP, solver: Solver | str = DEFAULT_SOLVER, *,
                 strict: bool = False, cross_check: bool = False,
                 settings: SolverSettings | None = None, shortcut: bool = True) -> None:
        self.method = Method(method)
        self.shortcut = shortcut
        self.solver = Solver(solver) if self.method is Method.QP else None
        self.strict = strict
        self.cross_check = cross_check
        self._backend: QPSolver | None = (
            make_solver(self.solver.value, settings) if self.solver is not None else None)

    def reset(self) -> None:
        """Drop the solver workspace and warm start."""
        if self._backend is not None:
            self._backend.reset()

    def clear_warm_start(self) -> None:
        """Make the next solve start cold (no state of earlier solves steers it)."""
        if self._backend is not None:
            self._backend.clear_warm_start()

    def solve(self, source: Problem | Step, *, strict: bool | None = None,
              cross_check: bool | None = None) -> Result:
        """Joint velocities for a raw-mode :class:`~qpredund.Problem` or a model-path
        :class:`~qpredund.step.Step` (the same QP either way,
        :func:`~qpredund.formulation.formulate`); see the module docstring."""
        started = time.perf_counter()
        bounded = source.has_bounds if isinstance(source, Problem) else source.bounded
        return self._solve(formulate(source), started, strict, cross_check, bounded)

    def _solve(self, qp: QuadraticProgram, started: float, strict: bool | None,
               cross_check: bool | None, bounded: bool) -> Result:
        if self.method is Method.QP:
            answer = self._solve_qp(qp, self.strict if strict is None else strict)
        else:
            answer = self._solve_closed_form(qp)
        check = self.cross_check if cross_check is None else cross_check
        difference = None
        if check and answer.qdot is not None:
            try:
                difference = relative_difference(answer.qdot, closed_form.weighted_closed_form(qp))
            except NotPositiveDefinite:
                difference = None
        elapsed = time.perf_counter() - started
        return self._result(qp, answer, elapsed, difference, bounded)

    # -- the QP ------------------------------------------------------------------------------

    def _solve_qp(self, qp: QuadraticProgram, strict: bool) -> _Answer:
        try:
            optimum: TaskOptimum | None = task_optimum(
                qp.P, qp.q, qp.A, qp.b, floor=qp.eigenvalue_floor)
        except NotPositiveDefinite:
            optimum = None
        if self.shortcut and optimum is not None:
            residual = _residual_if_feasible(qp, optimum.qdot)
            if residual is not None and (
                    optimum.unfloored or floored_hessian(qp.P, qp.eigenvalue_floor) is qp.P):
                return _Answer(optimum.qdot, Status.OK, SHORTCUT_MESSAGE, 1.0, shortcut=True,
                               residual=residual)
        program = scaled_task_program(qp, optimum)
        output, x = self._run(program)
        factor = 1.0
        while (x is not None and program.scale(x) < 1.0 - SCALE_TOLERANCE
               and factor < MAX_WEIGHT_FACTOR and can_increase(
                   program, x, program.dof, (program.dof + 1,) if program.has_relaxation else ())):
            # s could still grow: cost (3)'s slope at the bounded optimum exceeded w1 (estimated
            # without the bounds), so the penalty was not exact. Heavier weights, solved again.
            factor *= WEIGHT_STEP
            program = scaled_task_program(qp, optimum, weight_factor=factor)
            output, x = self._run(program)
        if x is None:
            if output.outcome is SolverOutcome.INFEASIBLE:
                return _Answer(None, Status.INFEASIBLE,
                               "no joint velocity within the bounds and constraints, even at rest"
                               + (" with relaxed acceleration limits" if program.has_relaxation
                                  else ""),
                               0.0, output.iterations)
            return _Answer(None, Status.SOLVER_FAILED, output.detail, 0.0, output.iterations)
        qdot, scale, sigma = program.qdot(x), program.scale(x), program.sigma(x)
        if sigma <= RELAXATION_NOISE:
            sigma = 0.0
        note = (f"; acceleration limits widened by {sigma:.6g} qddot_max dt (rest was infeasible)"
                if sigma else "")
        if scale >= 1.0 - SCALE_TOLERANCE:
            return _Answer(qdot, Status.OK, output.detail + note, 1.0, output.iterations, sigma)
        if strict:
            return _Answer(None, Status.INFEASIBLE,
                           f"bounds allow at most {scale:.6g} of the end-effector velocity" + note,
                           scale, output.iterations, sigma)
        return _Answer(qdot, Status.SCALED,
                       f"end-effector speed scaled to {scale:.6g} to fit the bounds" + note,
                       scale, output.iterations, sigma)

    def _run(self, program: ScaledTaskProgram) -> tuple[SolverOutput, FloatArray | None]:
        """Solve ``program`` and check the answer; one cold retry when the solver fails or its
        answer fails the checks (a stale warm start can stall, or end on a wrong active set: DAQP
        warm on a Panda's step in contact with a leaf returned an answer outside a damper row, cold
        it is exact). Every backend's answer is exact (an iterative one's is finished by its active
        set: :mod:`.solvers.polish`), and its infeasibility verdict a certificate."""
        assert self._backend is not None
        output = self._backend.solve(program)
        solved = output.x is not None and output.outcome is SolverOutcome.SOLVED
        x = _checked(program, output.x) if solved and output.x is not None else None
        if x is None and output.outcome is not SolverOutcome.INFEASIBLE and self._backend.warm_starts:
            self._backend.reset()
            output = self._backend.solve(program)
        if output.x is None or output.outcome is not SolverOutcome.SOLVED:
            return output, None
        return output, _checked(program, output.x)

    # -- the closed forms --------------------------------------------------------------------

    def _solve_closed_form(self, qp: QuadraticProgram) -> _Answer:
        try:
            qdot = _CLOSED_FORMS[self.method](qp)
        except NotPositiveDefinite as exc:
            return _Answer(None, Status.SINGULAR, str(exc), 0.0)
        if not np.isfinite(qdot).all():
            return _Answer(None, Status.SINGULAR, "non-finite closed-form solution", 0.0)
        return _Answer(qdot, Status.OK, "", 1.0)

    def _result(self, qp: QuadraticProgram, answer: _Answer, elapsed: float,
                difference: float | None, bounded: bool) -> Result:
        qdot = answer.qdot
        if qdot is None:
            return _new_result(qdot=None, status=answer.status, method=self.method,
                               solver=self.solver, message=answer.message,
                               task_scale=answer.task_scale, ee_residual=0.0, cost=0.0,
                               active_bounds=(), active_constraints=(), solve_time_s=elapsed,
                               cross_check_max_diff=difference, iterations=answer.iterations,
                               acceleration_relaxation=answer.relaxation,
                               shortcut=answer.shortcut)
        qdot.setflags(write=False)
        closed = self.method is not Method.QP
        fields: dict[str, object] = {}
        if not (bounded and closed):
            fields["message"] = answer.message      # else it may name joints beyond a bound
        return _new_result(qdot=qdot, status=answer.status, method=self.method,
                           solver=self.solver, task_scale=answer.task_scale,
                           solve_time_s=elapsed, cross_check_max_diff=difference,
                           iterations=answer.iterations,
                           acceleration_relaxation=answer.relaxation, shortcut=answer.shortcut,
                           _derivation=partial(_derived_fields, qp, qdot, answer, bounded,
                                               closed), **fields)


def _derived_fields(qp: QuadraticProgram, qdot: FloatArray, answer: _Answer, bounded: bool,
                    closed: bool) -> dict[str, object]:
    """The :class:`Result` fields derived from ``qdot`` and ``qp`` (computed on first read:
    :class:`~qpredund.result.Result`): ``ee_residual``, ``cost``, ``active_bounds``,
    ``active_constraints`` and, for a closed form with bounds, ``message``."""
    residual = answer.residual
    if residual is None:
        task_error = qp.A @ qdot
        task_error -= answer.task_scale * qp.b
        residual = math.sqrt(float(task_error @ task_error))
    derived: dict[str, object] = {
        "ee_residual": residual, "cost": qp.reference_cost(qdot),
        "active_bounds": (), "active_constraints": _active_inequalities(qp, qdot,
                                                                        answer.relaxation)}
    if bounded:
        derived["active_bounds"], beyond = _active_bounds(qp, qdot)
        if closed:
            derived["message"] = (f"{len(beyond)} joint(s) beyond their velocity bounds "
                                  f"(the closed form ignores bounds): {list(beyond)}"
                                  if beyond else answer.message)
    return derived


def _new_result(**fields: object) -> Result:
    """``Result(**fields)`` with every field given (or a ``_derivation`` of the derived ones),
    without the frozen dataclass's ``__init__`` (one ``object.__setattr__`` per field, 2-3 µs of
    the 7-DoF step): a frozen dataclass's fields are its instance ``__dict__``.
    tests/test_shortcut.py checks it equals ``Result(...)``."""
    result = Result.__new__(Result)
    result.__dict__.update(fields)
    return result


def _residual_if_feasible(qp: QuadraticProgram, qdot: FloatArray) -> float | None:
    """``|J_n qd - Xd_n|`` when ``qdot`` is within the bounds and every row exactly and meets
    the task to :data:`TASK_TOLERANCE` ``max(1, |Xd_n|)``; ``None`` otherwise (and for a NaN)."""
    if _beyond_bounds(qp, qdot, first=True):
        return None
    if qp.n_in and not (qp.G @ qdot <= qp.h).all():
        return None
    residual = qp.A @ qdot
    residual -= qp.b
    squared = float(residual @ residual)
    if not squared <= TASK_TOLERANCE ** 2 * max(1.0, float(qp.b @ qp.b)):
        return None
    return math.sqrt(squared)


def _checked(program: ScaledTaskProgram, x: FloatArray | None) -> FloatArray | None:
    """``x = (qd, s[, sigma])`` with bound noise clipped, or ``None`` when it is not a trustworthy
    answer: outside the bounds, the rows (widened by ``sigma``) or the task ``J_n qd = s Xd_n``
    beyond the tolerances."""
    return checked_solution(program, x, program.source.b)


def checked_solution(program: DenseQP, x: FloatArray | None, task: FloatArray) -> FloatArray | None:
    """``x`` with bound noise clipped, or ``None`` when it is outside ``program``'s bounds or rows,
    or misses ``A x = b`` by more than :data:`TASK_TOLERANCE` ``max(1, |task|)``."""
    if x is None or x.shape != (program.n,) or not np.isfinite(x).all():
        return None
    clipped = np.clip(x, program.lb, program.ub)
    if (np.abs(clipped - x) > BOUND_NOISE * (1.0 + np.abs(x))).any():
        return None
    if not program.rows_hold(clipped, INEQUALITY_TOLERANCE):
        return None
    residual = program.A @ clipped - program.b
    if residual @ residual > TASK_TOLERANCE ** 2 * max(1.0, float(task @ task)):
        return None
    return clipped


#: Up to this many joints the bound tests run on Python floats (a few numpy calls on a 7-vector
#: cost more than the loop); above it, vectorised. Both give the same answer.
_SMALL = 24


def _beyond_bounds(qp: QuadraticProgram, qdot: FloatArray, first: bool = False
                   ) -> tuple[int, ...]:
    """Joints with ``qd_j < lb_j`` or ``qd_j > ub_j`` (or NaN); ``first``: stop at the first."""
    if qdot.shape[0] > _SMALL:
        beyond = np.flatnonzero(~((qdot >= qp.lb) & (qdot <= qp.ub)))
        return tuple(beyond[:1 if first else None].tolist())
    found = []
    for j, (x, low, high) in enumerate(zip(qdot.tolist(), qp.lb.tolist(), qp.ub.tolist())):
        if not low <= x <= high:
            found.append(j)
            if first:
                break
    return tuple(found)


def _active_bounds(qp: QuadraticProgram, qdot: FloatArray) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """``(at, beyond)``: the joints within :data:`ACTIVE_TOLERANCE` ``(1 + |qd_j|)`` of (or
    beyond) a bound, and those strictly beyond one (the closed forms' message)."""
    if qdot.shape[0] > _SMALL:
        tolerance = ACTIVE_TOLERANCE * (1.0 + np.abs(qdot))
        at = (qdot <= qp.lb + tolerance) | (qdot >= qp.ub - tolerance)
        outside = (qdot < qp.lb) | (qdot > qp.ub)
        return (tuple(np.flatnonzero(at).tolist()) if at.any() else (),
                tuple(np.flatnonzero(outside).tolist()) if outside.any() else ())
    found, beyond = [], []
    for j, (x, low, high) in enumerate(zip(qdot.tolist(), qp.lb.tolist(), qp.ub.tolist())):
        tolerance = ACTIVE_TOLERANCE * (1.0 + abs(x))
        if x <= low + tolerance or x >= high - tolerance:
            found.append(j)
            if x < low or x > high:
                beyond.append(j)
    return tuple(found), tuple(beyond)


def _active_inequalities(qp: QuadraticProgram, qdot: FloatArray,
                         relaxation: float) -> tuple[str, ...]:
    if not qp.n_in:
        return ()
    slack = qp.h - qp.G @ qdot
    if relaxation and qp.relaxation is not None:
        slack = slack + relaxation * qp.relaxation
    # A row with h = +inf is absent (an inactive constraint row); it is never active.
    active = np.flatnonzero(np.isfinite(qp.h)
                            & (slack <= ACTIVE_TOLERANCE * np.maximum(1.0, np.abs(qp.h))))
    labels = qp.labels or tuple(f"row{i}" for i in range(qp.n_in))
    return tuple(labels[i] for i in active)


def solve(problem: Problem, method: Method | str = Method.QP, solver: Solver | str = DEFAULT_SOLVER,
          *, strict: bool = False, cross_check: bool = False) -> Result:
    """One-shot :meth:`Controller.solve` (sets a solver up each call: use a Controller in a loop)."""
    return Controller(method, solver, strict=strict, cross_check=cross_check).solve(problem)
