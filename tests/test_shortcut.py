"""The QP's shortcut: Eq. (21) answers without a solver call exactly when no bound or row is active."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from qpredund import Controller, Problem, Status, Term, formulate
from qpredund.kkt import task_optimum
from qpredund.controller import SHORTCUT_MESSAGE, relative_difference
from qpredund.kkt import floored_hessian

from strategies import problems

SOLVERS = ("daqp", "proxsuite", "osqp")
FAST = settings(max_examples=40, deadline=None)


@pytest.mark.parametrize("solver", SOLVERS)
@FAST
@given(problem=problems(bounded="wide"))
def test_the_shortcut_answer_is_the_solvers_answer(solver: str, problem: Problem) -> None:
    short = Controller("qp", solver).solve(problem)
    called = Controller("qp", solver, shortcut=False).solve(problem)
    assert not called.shortcut and called.status is Status.OK
    assume(short.shortcut)        # (a floored Sigma1^ falls through: tested below)
    assert short.status is Status.OK and short.iterations == 0 and short.task_scale == 1.0
    assert short.message == SHORTCUT_MESSAGE
    assert short.solver is called.solver
    assert short.active_bounds == () and short.active_constraints == ()
    # Every solver is exact on its active set (DAQP's own; OSQP's and ProxQP's iterates finished
    # on theirs): 1e-8 (ProxQP unfinished left 2e-7 on an ill-conditioned example, |qd| ~ 90).
    assert relative_difference(short.qdot, called.qdot) <= 1e-8
    assert short.cost == pytest.approx(called.cost, rel=1e-6, abs=1e-9)
    assert short.ee_residual <= 1e-9 * max(1.0, float(np.abs(problem.ee_velocity).max()))


@FAST
@given(problem=problems(bounded="binding"))
def test_a_binding_bound_falls_through_to_the_solver(problem: Problem) -> None:
    qp = formulate(problem)
    optimum = task_optimum(qp.P, qp.q, qp.A, qp.b).qdot
    assume(np.any(optimum < problem.qdot_min) or np.any(optimum > problem.qdot_max))
    short = Controller("qp", "daqp").solve(problem)
    called = Controller("qp", "daqp", shortcut=False).solve(problem)
    assert not short.shortcut
    np.testing.assert_array_equal(short.qdot, called.qdot)
    assert short.message == called.message and short.iterations == called.iterations > 0


def _one_row_problem(bound: float) -> Problem:
    """A 3-joint problem whose Eq. (21) answer has ``qd_0 = 0.25``, with the row ``qd_0 <= bound``."""
    jacobian = np.array([[1.0, 1.0, 0.0]])
    return Problem([Term(np.eye(3), [0.0, 0.0, 0.0])], jacobian, [0.5],
                   inequality_matrix=np.array([[1.0, 0.0, 0.0]]), inequality_bound=[bound],
                   inequality_labels=["cap"])


def test_a_row_that_the_optimum_meets_takes_the_shortcut_and_one_it_violates_does_not() -> None:
    controller = Controller("qp", "daqp")
    free = controller.solve(_one_row_problem(1.0))
    assert free.shortcut and free.active_constraints == ()
    np.testing.assert_allclose(free.qdot, [0.25, 0.25, 0.0], atol=1e-12)
    capped = controller.solve(_one_row_problem(0.1))
    assert not capped.shortcut and capped.active_constraints == ("cap",)
    np.testing.assert_allclose(capped.qdot, [0.1, 0.4, 0.0], atol=1e-7)
    inactive = controller.solve(_one_row_problem(np.inf))   # h = +inf: an absent row
    assert inactive.shortcut


def test_a_floored_hessian_falls_through_to_the_solver() -> None:
    # the third joint moves no control point and not the task: Sigma1^ is singular
    problem = Problem([Term(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), [0.1, 0.0])],
                      np.array([[1.0, 1.0, 0.0]]), [0.2])
    qp = formulate(problem)
    assert floored_hessian(qp.P) is not qp.P
    result = Controller("qp", "daqp").solve(problem)
    assert result.status is Status.OK and not result.shortcut
    np.testing.assert_allclose(result.qdot[2], 0.0, atol=1e-9)   # the minimum-norm optimum


@FAST
@given(problem=problems(bounded="wide"), scale=st.floats(-12.0, 0.0))
def test_the_certificate_never_skips_a_floor(problem: Problem, scale: float) -> None:
    # squeeze one direction of Sigma1^ by 10^scale so that some problems need the floor
    qp = formulate(problem)
    values, vectors = np.linalg.eigh(qp.P)
    values[0] *= 10.0 ** scale
    hessian = (vectors * values) @ vectors.T
    hessian = 0.5 * (hessian + hessian.T)
    try:
        optimum = task_optimum(hessian, qp.q, qp.A, qp.b)
    except np.linalg.LinAlgError:
        return
    if optimum.unfloored:
        assert floored_hessian(hessian) is hessian


def test_the_shortcut_is_deterministic_warm_or_cold() -> None:
    rng = np.random.default_rng(7)
    problems_ = [Problem([Term(rng.normal(size=(4, 6)), rng.normal(size=4))],
                         rng.normal(size=(2, 6)), rng.normal(size=2) * 0.1,
                         -10.0 * np.ones(6), 10.0 * np.ones(6)) for _ in range(5)]
    binding = Problem([Term(np.eye(6), np.full(6, 50.0))], np.ones((1, 6)), [0.0],
                      -np.ones(6), np.ones(6))
    cold = [Controller("qp", "daqp").solve(p) for p in problems_]
    warm = Controller("qp", "daqp")
    warm.solve(binding)
    for problem, alone in zip(problems_, cold):
        assert alone.shortcut
        np.testing.assert_array_equal(warm.solve(problem).qdot, alone.qdot)


@pytest.mark.parametrize("method, solver", [("qp", "daqp"), ("qp", "proxsuite"),
                                            ("closed-form", "daqp")])
def test_results_are_complete_dataclass_values(method: str, solver: str) -> None:
    """The controller fills every field of its Results (built without the dataclass __init__)."""
    from dataclasses import fields

    from qpredund import Result

    assert not hasattr(Result, "__post_init__")    # _new_result would skip it
    problems_ = [_one_row_problem(1.0), _one_row_problem(0.1),
                 Problem([Term(np.eye(2), [0.0, 0.0])], np.array([[1.0, 1.0]]), [-0.5],
                         [0.1, 0.1], [1.0, 1.0])]           # infeasible: no qdot
    for problem in problems_:
        result = Controller(method, solver).solve(problem)
        names = {f.name for f in fields(Result)}
        assert set(vars(result)) <= names | {"_derivation"}    # derived fields: on first read
        rebuilt = Result(**{name: getattr(result, name) for name in names})
        assert set(vars(result)) == names                      # all computed, derivation dropped
        assert repr(rebuilt) == repr(result)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dof=st.integers(1, 40))
def test_bound_lists_on_python_floats_equal_the_vectorised_ones(seed: int, dof: int) -> None:
    from unittest import mock

    import qpredund.controller as module

    rng = np.random.default_rng(seed)
    lower = -rng.uniform(0.1, 1.0, dof)
    upper = rng.uniform(0.1, 1.0, dof)
    pick = rng.integers(0, 3, dof)          # near the lower bound, the upper one, or inside
    qdot = np.where(pick == 0, lower, np.where(pick == 1, upper, 0.0))
    qdot = qdot + rng.choice([0.0, 1e-7, -1e-7, 0.3, -0.3, 2.0], size=dof)
    qp = formulate(Problem([], np.ones((1, dof)), [0.0], lower, upper))
    answers = []
    for small in (-1, 1000):      # always vectorised, always Python floats
        with mock.patch.object(module, "_SMALL", small):
            answers.append((module._active_bounds(qp, qdot),
                            module._beyond_bounds(qp, qdot), module._beyond_bounds(qp, qdot, True)))
    assert answers[0] == answers[1]
