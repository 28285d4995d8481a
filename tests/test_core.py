"""The core: formulation, Eq. (21) and its variants, the bounded QP, infeasible bounds."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from scipy.optimize import linprog

from qpredund import Controller, InvalidProblem, Method, Problem, Status, Term, formulate, solve
from qpredund.controller import relative_difference
from qpredund.kkt import floored_hessian
from qpredund.examples import PAPER_THETA0, paper_example, planar_point_jacobian

from exact import assert_exact, lp_scale, minimum_norm_optimum
from strategies import one_active_bound, problems, singular_problems

#: Every solver, each held to the random-problem accuracy tests (issue 28: OSQP and ProxQP are
#: finished by the active set of their iterate, qpredund/solvers/polish.py).
SOLVERS = ("osqp", "proxsuite", "daqp")
FAST = settings(max_examples=40, deadline=None)


def explicit_eq21(problem: Problem, use_sigma2_hat: bool) -> np.ndarray:
    """Eq. (21) transcribed literally with explicit inverses: an independent check only."""
    qp = formulate(problem)
    W_inv = np.linalg.inv(qp.P)
    J = problem.ee_jacobian
    J_plus = W_inv @ J.T @ np.linalg.inv(J @ W_inv @ J.T)
    sigma2 = -qp.q if use_sigma2_hat else qp.sigma2
    return J_plus @ problem.ee_velocity + (np.eye(problem.dof) - J_plus @ J) @ W_inv @ sigma2


# -- the formulation ---------------------------------------------------------------------------

def test_formulation_matches_the_notes() -> None:
    problem = paper_example()
    qp = formulate(problem)
    sigma1 = sum(2 * t.weight * t.jacobian.T @ t.jacobian for t in problem.terms)
    sigma2 = sum(2 * t.weight * t.jacobian.T @ t.velocity for t in problem.terms)
    J, Xd = problem.ee_jacobian, problem.ee_velocity
    np.testing.assert_allclose(qp.sigma1, sigma1)
    np.testing.assert_allclose(qp.sigma2, sigma2)
    np.testing.assert_allclose(qp.P, sigma1 + 2 * J.T @ J)
    np.testing.assert_allclose(qp.q, -(sigma2 + 2 * J.T @ Xd))
    np.testing.assert_array_equal(qp.A, J)
    np.testing.assert_array_equal(qp.b, Xd)
    assert "Sigma1^" in qp.describe()


def test_sigma1_is_singular_on_the_planar_arm_and_sigma1_hat_is_not() -> None:
    qp = formulate(paper_example())
    assert np.linalg.matrix_rank(qp.sigma1) < 3     # links 1-2 do not move with joint 3
    assert np.all(np.linalg.eigvalsh(qp.P) > 0)


# -- the closed forms --------------------------------------------------------------------------

@FAST
@given(problems())
def test_closed_form_satisfies_kkt_and_equals_pseudo_inverse_formula(problem: Problem) -> None:
    result = solve(problem, "closed-form")
    assert result.status is Status.OK
    qp = formulate(problem)
    qd = result.qdot
    np.testing.assert_allclose(problem.ee_jacobian @ qd, problem.ee_velocity, atol=1e-9)
    stationarity = qp.P @ qd + qp.q                     # must lie in range(J_n')
    multipliers, *_ = np.linalg.lstsq(problem.ee_jacobian.T, -stationarity, rcond=None)
    np.testing.assert_allclose(stationarity + problem.ee_jacobian.T @ multipliers, 0, atol=1e-8)
    for hat in (True, False):  # Sigma2 or Sigma2^ give the same qd (paper notes)
        np.testing.assert_allclose(qd, explicit_eq21(problem, hat), rtol=1e-7, atol=1e-9)


@FAST
@given(problems())
def test_ee_weight_never_changes_the_closed_form(problem: Problem) -> None:
    heavier = Problem(problem.terms, problem.ee_jacobian, problem.ee_velocity, ee_weight=7.5)
    np.testing.assert_allclose(solve(heavier, "closed-form").qdot, solve(problem, "closed-form").qdot,
                               rtol=1e-7, atol=1e-9)


@FAST
@given(problems())
def test_particular_and_moore_penrose_variants_match_their_formulas(problem: Problem) -> None:
    qp = formulate(problem)
    J, Xd = problem.ee_jacobian, problem.ee_velocity
    W_inv = np.linalg.inv(qp.P)
    J_plus = W_inv @ J.T @ np.linalg.inv(J @ W_inv @ J.T)
    J_star = np.linalg.pinv(J)
    null = np.eye(problem.dof) - J_star @ J
    expected = {
        "closed-form-particular": J_plus @ Xd,                               # Fig. 3
        "moore-penrose": J_star @ Xd + null @ W_inv @ qp.sigma2,             # Fig. 4
        "moore-penrose-particular": J_star @ Xd,                             # Fig. 5
    }
    for method, value in expected.items():
        result = solve(problem, method)
        assert result.status is Status.OK
        np.testing.assert_allclose(result.qdot, value, rtol=1e-7, atol=1e-9, err_msg=method)
        np.testing.assert_allclose(J @ result.qdot, Xd, atol=1e-9)


def test_planar_arm_at_theta0_hand_checked() -> None:
    # At theta0 = (pi, -pi/2, 0) the joints sit at (0,0), (-1,0), (-1,1) and the ee at (-1,2).
    q = np.array(PAPER_THETA0)
    np.testing.assert_allclose(planar_point_jacobian((1, 1, 1), q, 3), [[-2, -2, -1], [-1, 0, 0]],
                               atol=1e-12)
    np.testing.assert_allclose(planar_point_jacobian((1, 1, 1), q, 2), [[-1, -1, 0], [-1, 0, 0]],
                               atol=1e-12)
    # ee along +x at 0.1 m/s, links pulled along -x at 0.02 m/s: vy_ee = -qd1 = 0, the link-2
    # term wants -qd2 = -0.02, so qd2 = 0.02 and -2 qd2 - qd3 = 0.1 gives qd3 = -0.14.
    expected = {None: [0.0, 0.02, -0.14], 0.12: [0.0, 0.01, -0.12]}
    for limit, qdot in expected.items():
        problem = paper_example(qdot_limit=limit)
        for solver in SOLVERS:
            result = solve(problem, "qp", solver)
            assert result.status is Status.OK
            np.testing.assert_allclose(result.qdot, qdot, atol=1e-6)
    np.testing.assert_allclose(solve(paper_example(), "closed-form").qdot, expected[None], atol=1e-12)
    # |qd| <= 0.03 admits at most vx = 2 * 0.03 + 0.03 = 0.09 of the 0.1 asked: s* = 0.9.
    for solver in SOLVERS:
        result = solve(paper_example(qdot_limit=0.03), "qp", solver)
        assert result.status is Status.SCALED
        assert result.task_scale == pytest.approx(0.9, abs=1e-4)
        np.testing.assert_allclose(result.qdot, [0.0, -0.03, -0.03], atol=1e-6)


def test_singular_hessian_gives_status_singular_not_garbage() -> None:
    # ee_weight = 0 and a term blind to joint 3: Sigma1^ is singular.
    problem = Problem([Term(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), [0.1, 0.0], 1.0)],
                      np.array([[1.0, 1.0, 1.0]]), [0.2], ee_weight=0.0)
    for method in ("closed-form", "closed-form-particular", "moore-penrose"):
        result = solve(problem, method)
        assert result.status is Status.SINGULAR, method
        assert result.qdot is None and "positive definite" in result.message or "singular" in result.message
    # The QP needs no inverse: J_n fixes the remaining direction.
    result = solve(problem, "qp")
    assert result.status is Status.OK
    np.testing.assert_allclose(result.qdot, [0.1, 0.0, 0.1], atol=1e-6)


def test_rank_deficient_task_jacobian_is_singular() -> None:
    problem = Problem([Term(np.eye(3), [0.0, 0.0, 0.0])], np.array([[1.0, 0, 0], [2.0, 0, 0]]),
                      [0.1, 0.2])
    assert solve(problem, "closed-form").status is Status.SINGULAR
    assert solve(problem, "moore-penrose-particular").status is Status.SINGULAR


# -- the QP ------------------------------------------------------------------------------------

@pytest.mark.parametrize("solver", SOLVERS)
@FAST
@given(problem=problems(bounded="wide"))
def test_qp_equals_closed_form_while_no_bound_binds(solver: str, problem: Problem) -> None:
    reference = solve(problem, "closed-form").qdot
    assume(np.max(np.abs(reference)) < 100.0)
    # Where Sigma1^'s condition number exceeds 1e6 the eigenvalue floor lifts the smallest
    # eigenvalue (by design: near-singular arms get the near-minimum-norm answer), so Eq. (21),
    # which uses Sigma1^ as it is, is the reference only where the floor leaves it alone.
    qp = formulate(problem)
    assume(floored_hessian(qp.P) is qp.P)
    # shortcut=False: the solver itself, not the Eq. (21) answer the shortcut would return
    result = Controller("qp", solver, cross_check=True, shortcut=False).solve(problem)
    assert result.status is Status.OK, result.message
    assert relative_difference(result.qdot, reference) <= 1e-6
    assert result.cross_check_max_diff <= 1e-6


@pytest.mark.parametrize("solver", SOLVERS)
@FAST
@given(problem=problems(bounded="binding"))
def test_qp_respects_bounds_and_meets_the_task_when_bounds_bind(solver: str, problem: Problem) -> None:
    unbounded = solve(problem, "closed-form").qdot
    assume(np.any(np.abs(unbounded) > 1.0 + 1e-3))
    result = solve(problem, "qp", solver)
    assert result.status is Status.OK, result.message
    assert result.active_bounds, "the bounds bind, so some joint must sit at one"
    # The exact optimum (an independent solve of the QP at s = 1) to 1e-6 relative.
    assert_exact(problem, result.qdot, result.task_scale, label=solver)


@pytest.mark.parametrize("solver", SOLVERS)
@settings(max_examples=60, deadline=None)
@given(case=one_active_bound())
def test_one_active_bound_on_a_conditioned_hessian_is_exact(solver: str, case) -> None:
    """Issue 28's hidden family: n = 3, cond(Sigma1^) = 240, exactly one bound active (some barely:
    the unbounded optimum up to 1e-6 beyond it); ProxQP's answer was 2.1e-6 relative off the exact
    optimum on one such case, and the polish of its iterate skipped it."""
    problem, optimum = case
    for shortcut in (True, False):
        result = Controller("qp", solver, shortcut=shortcut).solve(problem)
        assert result.status is Status.OK, result.message
        assert np.max(np.abs(result.qdot - optimum)) <= 1e-6 * max(1.0, np.max(np.abs(optimum)))
        assert_exact(problem, result.qdot, result.task_scale, label=solver)


def _feasible(problem: Problem, scale: float) -> bool:
    """Is there qd in the bounds with J qd = scale Xd? (a zero-objective LP)"""
    out = linprog(np.zeros(problem.dof), A_eq=problem.ee_jacobian, b_eq=scale * problem.ee_velocity,
                  bounds=list(zip(problem.qdot_min, problem.qdot_max)), method="highs-ipm")
    return out.status == 0


def _largest_scale_by_bisection(problem: Problem) -> float:
    if _feasible(problem, 1.0):
        return 1.0
    low, high = 0.0, 1.0
    while high - low > 1e-6:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if _feasible(problem, middle) else (low, middle)
    return low


@pytest.mark.parametrize("solver", SOLVERS)
@settings(max_examples=25, deadline=None)
@given(problem=problems(bounded="tight"))
def test_scaled_case_is_lexicographic(solver: str, problem: Problem) -> None:
    expected_scale = _largest_scale_by_bisection(problem)
    result = solve(problem, "qp", solver)
    if expected_scale == 1.0:
        assert result.status is Status.OK
        return
    assert result.status is Status.SCALED, result.message
    assert result.task_scale == pytest.approx(expected_scale, abs=1e-4)
    qd = result.qdot
    assert np.all(qd >= problem.qdot_min - 1e-9) and np.all(qd <= problem.qdot_max + 1e-9)
    np.testing.assert_allclose(problem.ee_jacobian @ qd, result.task_scale * problem.ee_velocity,
                               atol=1e-5)
    assert result.ee_residual <= 1e-5
    strict = solve(problem, "qp", solver, strict=True)
    assert strict.status is Status.INFEASIBLE and strict.qdot is None
    assert strict.task_scale == pytest.approx(expected_scale, abs=1e-4)


@pytest.mark.parametrize("solver", SOLVERS)
def test_bounds_that_exclude_rest_are_infeasible(solver: str) -> None:
    problem = Problem([], np.array([[1.0, 1.0]]), [0.5], [0.1, 0.1], [1.0, 1.0])
    assert solve(problem, "qp", solver).status is Status.OK
    stuck = Problem([], np.array([[1.0, -1.0]]), [5.0], [0.1, 0.1], [1.0, 1.0])
    result = solve(stuck, "qp", solver)
    assert result.status is Status.SCALED and result.task_scale == pytest.approx(0.18, abs=1e-4)
    impossible = Problem([], np.array([[1.0, 1.0]]), [-0.5], [0.1, 0.1], [1.0, 1.0])
    result = solve(impossible, "qp", solver)
    assert result.qdot is None
    # DAQP and OSQP certify infeasibility; ProxQP runs out of iterations without a verdict, and
    # the active-set polish from its iterate gives the certificate.
    assert result.status is Status.INFEASIBLE, result.message


@pytest.mark.parametrize("solver", SOLVERS)
def test_controller_warm_starts_and_follows_dimension_changes(solver: str) -> None:
    controller = Controller("qp", solver)
    first = controller.solve(paper_example(qdot_limit=0.12))
    again = controller.solve(paper_example(qdot_limit=0.12))
    np.testing.assert_allclose(first.qdot, again.qdot, atol=1e-7)
    bigger = Problem([], np.ones((2, 5)) + np.eye(2, 5), [0.1, 0.2], -np.ones(5), np.ones(5))
    assert controller.solve(bigger).status is Status.OK
    np.testing.assert_allclose(controller.solve(paper_example(qdot_limit=0.12)).qdot, first.qdot,
                               atol=1e-7)


def test_deterministic_given_the_same_input() -> None:
    problem = paper_example(qdot_limit=0.03)
    for method in [m.value for m in Method]:
        a, b = solve(problem, method), solve(problem, method)
        np.testing.assert_array_equal(a.qdot, b.qdot)


@pytest.mark.parametrize("solver", SOLVERS)
def test_inequality_rows_are_respected_and_reported(solver: str) -> None:
    base = paper_example()
    row = np.array([[0.0, 0.0, -1.0]])  # -qd3 <= 0.1  (qd3 >= -0.1)
    problem = Problem(base.terms, base.ee_jacobian, base.ee_velocity, inequality_matrix=row,
                      inequality_bound=[0.1], inequality_labels=("qd3 floor",))
    result = solve(problem, "qp", solver)
    assert result.status is Status.OK
    np.testing.assert_allclose(result.qdot, [0.0, 0.0, -0.1], atol=1e-6)
    assert result.active_constraints == ("qd3 floor",)


# -- validation --------------------------------------------------------------------------------

J2 = np.ones((2, 3))

INVALID = [
    (lambda: Term(np.ones(3), [1.0]), "jacobian: expected a 2-D"),
    (lambda: Term(J2, [1.0]), "velocity: has 1 values, expected 2"),
    (lambda: Term(J2, [1.0, np.nan]), "velocity[1]: invalid value nan"),
    (lambda: Term(np.array([[1.0, np.inf, 0], [0, 0, 0]]), [1, 1]), "non-finite value inf at (0, 1)"),
    (lambda: Term(J2, [1.0, 1.0], weight=-1.0), "weight: must be finite and >= 0, got -1.0"),
    (lambda: Term(J2, [1.0, 1.0], weight=float("nan")), "weight"),
    (lambda: Term(J2, [1.0, 1.0], weight="heavy"), "weight: not a number"),
    (lambda: Term([["a", "b"]], [1.0]), "not a numeric matrix"),
    (lambda: Problem([], np.ones((2, 0)), [1.0, 1.0]), "at least one DoF"),
    (lambda: Problem([], np.ones((0, 3)), []), "has no rows"),
    (lambda: Problem([], J2, [1.0]), "ee_velocity: has 1 values, expected 2"),
    (lambda: Problem([Term(np.ones((2, 4)), [0, 0])], J2, [1, 1]), "terms[0].jacobian: has 4 columns, expected 3"),
    (lambda: Problem([], J2, [1, 1], qdot_min=[0, 0, 1], qdot_max=[1, 1, 0.5]), "qdot_min[2] = 1.0 > qdot_max[2] = 0.5"),
    (lambda: Problem([], J2, [1, 1], qdot_min=[0, 0]), "qdot_min: has 2 values, expected 3"),
    (lambda: Problem([], J2, [1, 1], qdot_max=[1, -np.inf, 1]), "qdot_max[1]: invalid value -inf"),
    (lambda: Problem([], J2, [1, 1], ee_weight=-2), "ee_weight"),
    (lambda: Problem([], np.ones((2, 600)), [1, 1]), "exceed the limit of 512 DoF"),
    (lambda: Problem([], np.ones((100, 3)), np.ones(100)), "100 rows exceed the limit of 64"),
    (lambda: Problem(["term"], J2, [1, 1]), "terms[0]: expected a Term"),
    (lambda: Problem([], J2, [1, 1], inequality_matrix=np.ones((1, 3))), "give both or neither"),
]


@pytest.mark.parametrize("make, fragment", INVALID, ids=[f for _, f in INVALID])
def test_invalid_input_raises_invalid_problem_naming_the_field(make, fragment: str) -> None:
    with pytest.raises(InvalidProblem) as info:
        make()
    assert fragment in str(info.value)
    assert isinstance(info.value, ValueError)


def test_infinite_bounds_leave_a_side_open_and_problem_is_immutable() -> None:
    problem = Problem([], np.array([[1.0, 1.0]]), [3.0], [-np.inf, 0.0], [np.inf, 1.0])
    assert solve(problem, "qp").status is Status.OK
    with pytest.raises(ValueError):
        problem.ee_jacobian[0, 0] = 5.0


# -- the one QP: task scale, singular Hessians ----------------------------------------------------

@pytest.mark.parametrize("solver", SOLVERS)
@settings(max_examples=30, deadline=None)
@given(problem=problems(bounded="tight"))
def test_scale_matches_an_independent_lp_and_cost_an_independent_qp(solver: str,
                                                                     problem: Problem) -> None:
    """The task scale within 1e-5 of the LP's, the task met at it to 1e-6 and, on a thin feasible
    set where qd itself jumps with s, the cost at that s within 1e-6 of an independent QP's."""
    result = solve(problem, "qp", solver)
    assert result.ok, result.message
    assert (result.status is Status.OK) == (lp_scale(problem) >= 1.0 - 1e-7)
    assert_exact(problem, result.qdot, result.task_scale, label=solver)


@pytest.mark.parametrize("solver", SOLVERS)
@settings(max_examples=25, deadline=None)
@given(problem=singular_problems(), other=problems(bounded="wide", min_dof=4))
def test_singular_problems_give_the_minimum_norm_optimum_warm_or_cold(solver: str, problem: Problem,
                                                                      other: Problem) -> None:
    cold = Controller("qp", solver).solve(problem)
    assert cold.status is Status.OK, cold.message
    warm_controller = Controller("qp", solver)
    if other.dof == problem.dof:
        warm_controller.solve(other)      # a different problem first: the workspace is warm
    warm_controller.solve(problem)
    warm = warm_controller.solve(problem)
    assume(np.max(np.abs(minimum_norm_optimum(problem))) < 100.0)
    # Along the floored direction the curvature is 1e-6 of the largest, so rounding in the other
    # directions is amplified there; every solver ends on the exact solution of its active set
    # (DAQP's own, the polish of OSQP's and ProxQP's iterates), measured within 3e-7 relative.
    assert_exact(problem, cold.qdot, cold.task_scale, singular=True, label=solver)
    tolerance = 1e-6 * max(1.0, float(np.max(np.abs(cold.qdot))))
    assert np.max(np.abs(warm.qdot - cold.qdot)) <= tolerance


def test_the_eigenvalue_floor_leaves_well_posed_hessians_alone() -> None:
    qp = formulate(paper_example())
    assert floored_hessian(qp.P) is qp.P
    singular = np.diag([4.0, 1.0, 0.0])
    np.testing.assert_allclose(floored_hessian(singular), np.diag([4.0, 1.0, 4e-6]), atol=1e-15)
