"""The KKT polish of iterative solvers' answers (qpredund/solvers/polish.py)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from strategies import problems

from qpredund import Controller, Problem, Status, formulate
from qpredund.formulation import scaled_task_program
from qpredund.qp import DenseQP
from qpredund.solvers import make_solver
from qpredund.solvers.polish import polish


def _box_qp() -> DenseQP:
    """min 1/2 |x - (2, 0.5)|^2 s.t. x0 + x1 = 1.5 ... with x0 <= 1: optimum (1, 0.5)."""
    return DenseQP(P=np.eye(2), q=-np.array([2.0, 0.5]), A=np.array([[0.0, 1.0]]), b=np.array([0.5]),
                   lb=np.array([-5.0, -5.0]), ub=np.array([1.0, 5.0]), G=np.zeros((0, 2)), h=np.zeros(0))


def test_an_iterate_inside_a_binding_bound_is_moved_onto_it() -> None:
    polished = polish(_box_qp(), np.array([1.0 - 3e-7, 0.5 + 1e-8]))
    assert polished is not None
    np.testing.assert_allclose(polished, [1.0, 0.5], atol=1e-15)


def test_a_wrong_guess_is_refused() -> None:
    qp = _box_qp()
    # Near the lower bound of x0, far from the optimum: that bound would pull (negative multiplier).
    assert polish(qp, np.array([-5.0 + 1e-8, 0.5])) is None
    assert polish(qp, np.array([np.nan, 0.5])) is None


def test_a_row_is_polished_like_a_bound() -> None:
    qp = DenseQP(P=np.eye(2), q=-np.array([2.0, 0.5]), A=np.zeros((0, 2)), b=np.zeros(0),
                 lb=np.full(2, -5.0), ub=np.full(2, 5.0), G=np.array([[1.0, 1.0]]), h=np.array([1.0]))
    polished = polish(qp, np.array([0.75 - 1e-7, 0.25]))
    assert polished is not None
    np.testing.assert_allclose(polished, [1.25, -0.25], atol=1e-14)   # projection onto x0 + x1 = 1


@settings(max_examples=40, deadline=None)
@given(problem=problems(bounded="binding"))
def test_polished_iterative_solvers_match_the_active_set_solver(problem: Problem) -> None:
    """With binding bounds, ProxQP's answer is DAQP's (exact on its active set) to 1e-6: to
    rounding where the polish certifies its active set; a degenerate active set (more binding
    rows than free variables) is not polished, and ProxQP's iterate stands, 1e-8..1e-7 away."""
    exact = Controller("qp", "daqp", shortcut=False).solve(problem)
    polished = Controller("qp", "proxsuite", shortcut=False).solve(problem)
    assert exact.status is polished.status
    if exact.ok:
        assert exact.qdot is not None and polished.qdot is not None
        scale = max(1.0, float(np.max(np.abs(exact.qdot))))
        assert np.max(np.abs(polished.qdot - exact.qdot)) <= 1e-6 * scale
        assert abs(polished.task_scale - exact.task_scale) <= 1e-6


def test_the_polish_is_certified_on_a_raw_solver_iterate() -> None:
    """ProxQP's own iterate at its tolerance is polished to the exact active-set optimum."""
    from qpredund.examples import paper_example

    problem = paper_example()
    problem = Problem(problem.terms, problem.ee_jacobian, problem.ee_velocity,
                      qdot_min=np.full(problem.dof, -0.3), qdot_max=np.full(problem.dof, 0.3))
    program = scaled_task_program(formulate(problem))
    raw = make_solver("proxsuite").solve(program).x
    exact = make_solver("daqp").solve(program).x
    assert raw is not None and exact is not None
    polished = polish(program, raw)
    assert polished is not None
    assert np.max(np.abs(polished - exact)) <= 1e-9
    assert Controller("qp", "proxsuite").solve(problem).status in {Status.OK, Status.SCALED}
