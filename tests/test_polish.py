"""The exact finish of iterative solvers' answers (qpredund/solvers/polish.py): the KKT solve on
the guessed active set, and the dual active-set iteration when the guess is wrong."""

from __future__ import annotations

import daqp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import problems

from qpredund import Controller, Problem, Status, formulate
from qpredund.formulation import scaled_task_program
from qpredund.qp import DenseQP
from qpredund.solvers import Polished, make_solver
from qpredund.solvers.polish import can_increase, polish

SOLVERS = ("osqp", "proxsuite", "daqp")


def _box_qp() -> DenseQP:
    """min 1/2 |x - (2, 0.5)|^2 s.t. x1 = 0.5, x0 <= 1: optimum (1, 0.5)."""
    return DenseQP(P=np.eye(2), q=-np.array([2.0, 0.5]), A=np.array([[0.0, 1.0]]), b=np.array([0.5]),
                   lb=np.array([-5.0, -5.0]), ub=np.array([1.0, 5.0]), G=np.zeros((0, 2)), h=np.zeros(0))


def test_an_iterate_inside_a_binding_bound_is_moved_onto_it() -> None:
    found = polish(_box_qp(), np.array([1.0 - 3e-7, 0.5 + 1e-8]))
    assert found.x is not None and found.changes == 0
    np.testing.assert_allclose(found.x, [1.0, 0.5], atol=1e-15)


@pytest.mark.parametrize("start", [[-5.0 + 1e-8, 0.5], [0.0, 0.0], [np.nan, 0.5], None])
def test_a_wrong_guess_or_no_guess_ends_on_the_optimum(start) -> None:
    """Near the lower bound of x0 (it would pull: a negative multiplier), inside the box (the upper
    bound missed), not finite, or no iterate at all: the active-set iteration finds the optimum."""
    found = polish(_box_qp(), None if start is None else np.array(start))
    assert found.x is not None and not found.infeasible
    np.testing.assert_allclose(found.x, [1.0, 0.5], atol=1e-14)


def test_a_row_is_polished_like_a_bound() -> None:
    qp = DenseQP(P=np.eye(2), q=-np.array([2.0, 0.5]), A=np.zeros((0, 2)), b=np.zeros(0),
                 lb=np.full(2, -5.0), ub=np.full(2, 5.0), G=np.array([[1.0, 1.0]]), h=np.array([1.0]))
    found = polish(qp, np.array([0.75 - 1e-7, 0.25]))
    assert found.x is not None
    np.testing.assert_allclose(found.x, [1.25, -0.25], atol=1e-14)   # projection onto x0 + x1 = 1


def test_a_degenerate_active_set_is_finished() -> None:
    """A thin box 0 <= s <= 1e-12 and a row through the same vertex: the iterate sits on more
    binding rows than there are free variables (dependent ones among them), and the answer is the
    optimum all the same (issue 28: the former polish skipped such sets)."""
    qp = DenseQP(P=np.diag([1.0, 1e4]), q=np.array([-1.0, -3e4]), A=np.array([[1.0, -1.0]]),
                 b=np.zeros(1), lb=np.array([-1.0, 0.0]), ub=np.array([1.0, 1.0]),
                 G=np.array([[0.0, 1.0], [1.0, 0.0]]), h=np.array([1e-12, 1e-12]))
    found = polish(qp, np.array([1e-12 - 3e-9, 1e-12 - 2e-9]))
    assert found.x is not None
    np.testing.assert_allclose(found.x, [1e-12, 1e-12], rtol=1e-9, atol=1e-20)


def test_infeasible_constraints_give_a_certificate() -> None:
    qp = DenseQP(P=np.eye(2), q=np.zeros(2), A=np.array([[1.0, 1.0]]), b=np.array([-0.5]),
                 lb=np.full(2, 0.1), ub=np.full(2, 1.0), G=np.zeros((0, 2)), h=np.zeros(0))
    for start in (None, np.array([0.1, 0.1])):
        found = polish(qp, start)
        assert found.x is None and found.infeasible, found


@st.composite
def random_qps(draw) -> DenseQP:
    """A strictly convex QP with equality rows, bounds and rows; feasible when ``feasible``."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = draw(st.integers(2, 7))
    m = draw(st.integers(0, n - 1))
    k = draw(st.integers(0, 2 * n))
    root = rng.normal(size=(n, n))
    P = root @ root.T + float(10.0 ** rng.uniform(-4, 0)) * np.eye(n)
    inside = rng.uniform(-1.0, 1.0, size=n)
    A = rng.normal(size=(m, n))
    G = rng.normal(size=(k, n))
    slack = rng.uniform(0.0, 0.5, size=k) * (rng.uniform(size=k) < 0.7)   # some rows through it
    width = rng.uniform(0.0, 1.0, size=n)
    lb, ub = inside - width * (rng.uniform(size=n) < 0.8), inside + width
    if draw(st.booleans()):
        slack = -np.abs(slack) - 0.5 * (rng.uniform(size=k) < 0.3)     # maybe infeasible
    return DenseQP(P=P, q=rng.normal(size=n) * 10.0 ** rng.uniform(-1, 2), A=A, b=A @ inside,
                   lb=lb, ub=ub, G=G, h=G @ inside + slack)


def _daqp(qp: DenseQP) -> tuple[np.ndarray | None, int]:
    A = np.vstack([qp.A, qp.G])
    upper = np.concatenate([qp.ub, qp.b, qp.h])
    lower = np.concatenate([qp.lb, qp.b, np.full(qp.n_in, -np.inf)])
    sense = np.concatenate([np.zeros(qp.n), np.full(qp.n_eq, 5), np.zeros(qp.n_in)]).astype(np.int32)
    x, _, flag, _ = daqp.solve(qp.P, qp.q, A, upper, lower, sense, eps_prox=0.0, primal_tol=1e-12)
    return (np.asarray(x) if flag > 0 else None), flag


@settings(max_examples=150, deadline=None)
@given(qp=random_qps(), noise=st.sampled_from([0.0, 1e-7, 1e-3, 1.0]))
def test_the_active_set_iteration_solves_random_qps(qp: DenseQP, noise: float) -> None:
    """From cold, from the exact answer and from a perturbed one: DAQP's optimum (to 1e-8) or
    its infeasibility verdict (DAQP exit flag -1)."""
    exact, flag = _daqp(qp)
    rng = np.random.default_rng(0)
    starts = [None] if exact is None else [None, exact + noise * rng.normal(size=qp.n)]
    for start in starts:
        found = polish(qp, start)
        if exact is None:
            assert flag == -1, flag
            assert found.x is None and found.infeasible, found
            continue
        assert found.x is not None, found
        scale = max(1.0, float(np.max(np.abs(exact))))
        assert np.max(np.abs(found.x - exact)) <= 1e-8 * scale * max(1.0, np.linalg.cond(qp.P) * 1e-4)


def test_can_increase_follows_the_binding_rows() -> None:
    """x = (q, s) with q = s (one equality row) and q <= 0.5: at s = 0.5 s is as large as it can
    be; at s = 0.3 it can still grow; a unit row on s binds it alone."""
    qp = DenseQP(P=np.eye(2), q=np.zeros(2), A=np.array([[1.0, -1.0]]), b=np.zeros(1),
                 lb=np.array([-1.0, 0.0]), ub=np.array([0.5, 1.0]), G=np.zeros((0, 2)), h=np.zeros(0))
    assert not can_increase(qp, np.array([0.5, 0.5]), 1)
    assert can_increase(qp, np.array([0.3, 0.3]), 1)
    boxed = DenseQP(P=np.eye(2), q=np.zeros(2), A=np.zeros((0, 2)), b=np.zeros(0),
                    lb=np.full(2, -1.0), ub=np.full(2, 1.0), G=np.array([[0.0, 1.0]]), h=np.array([0.2]))
    assert not can_increase(boxed, np.array([0.0, 0.2]), 1)
    assert can_increase(boxed, np.array([0.0, 0.2]), 0)


@settings(max_examples=40, deadline=None)
@given(problem=problems(bounded="binding"))
def test_polished_iterative_solvers_match_the_active_set_solver(problem: Problem) -> None:
    """With binding bounds, OSQP's and ProxQP's answers are DAQP's (exact on its active set) to
    rounding: every iterate is finished on its certified active set, degenerate ones included."""
    exact = Controller("qp", "daqp", shortcut=False).solve(problem)
    for solver in ("osqp", "proxsuite"):
        polished = Controller("qp", solver, shortcut=False).solve(problem)
        assert exact.status is polished.status
        if exact.ok:
            assert exact.qdot is not None and polished.qdot is not None
            scale = max(1.0, float(np.max(np.abs(exact.qdot))))
            assert np.max(np.abs(polished.qdot - exact.qdot)) <= 1e-9 * scale
            assert abs(polished.task_scale - exact.task_scale) <= 1e-9


def test_the_polish_finishes_a_raw_solver_iterate() -> None:
    """A raw OSQP or ProxQP iterate at its tolerance is finished to the exact active-set optimum;
    make_solver wraps both backends so (raw=True: the backend alone)."""
    from qpredund.examples import paper_example

    problem = paper_example()
    problem = Problem(problem.terms, problem.ee_jacobian, problem.ee_velocity,
                      qdot_min=np.full(problem.dof, -0.3), qdot_max=np.full(problem.dof, 0.3))
    program = scaled_task_program(formulate(problem))
    exact = make_solver("daqp").solve(program).x
    assert exact is not None
    for solver in ("osqp", "proxsuite"):
        assert isinstance(make_solver(solver), Polished)
        raw = make_solver(solver, raw=True).solve(program).x
        assert raw is not None
        found = polish(program, raw)
        assert found.x is not None
        assert np.max(np.abs(found.x - exact)) <= 1e-9
        assert Controller("qp", solver).solve(problem).status in {Status.OK, Status.SCALED}
