"""The one-array ways in: Problem.from_buffer and build_problem equal the term-by-term problems,
and everything they cannot certify goes the long way, which raises naming the field; the one
assembly of the QP (formulate) equals Eqs. (9), (15) computed term by term."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qpredund import InvalidProblem, Problem, Term
from qpredund.robots import load_robot
from qpredund.step import build_problem

from test_request_path import _same


def _buffer(jacobian, velocity, ee, xd):
    return np.concatenate([np.ravel(jacobian), velocity, np.ravel(ee), xd]).astype(np.float64)


def test_from_buffer_equals_from_stacked_and_its_arrays_are_views() -> None:
    rng = np.random.default_rng(11)
    jacobian, velocity = rng.normal(size=(5, 4)), rng.normal(size=5)
    ee, xd = rng.normal(size=(2, 4)), rng.normal(size=2)
    lower, upper = -np.ones(4), np.ones(4)
    buffer = _buffer(jacobian, velocity, ee, xd)
    fast = Problem.from_buffer(buffer, 4, [3, 2], [0.5, 2.0], ["a", "b"], 2, lower.copy(),
                               upper.copy(), ee_weight=3.0)
    stacked = Problem.from_stacked(jacobian, velocity, [3, 2], [0.5, 2.0], ["a", "b"], ee, xd,
                                   qdot_min=lower, qdot_max=upper, ee_weight=3.0)
    assert fast is not None
    _same(fast, stacked)
    assert np.shares_memory(fast.reference_jacobian, buffer)
    assert np.shares_memory(fast.ee_velocity, buffer) and not buffer.flags.writeable
    assert [t.point for t in fast.terms] == ["a", "b"] and fast.terms[1].weight == 2.0


@pytest.mark.parametrize("change", ["nan", "inf", "huge", "short", "weight", "nan weight",
                                    "crossed", "infinite bound", "rows", "list"])
def test_from_buffer_returns_none_for_what_it_cannot_certify(change: str) -> None:
    rng = np.random.default_rng(12)
    buffer = _buffer(rng.normal(size=(5, 4)), rng.normal(size=5), rng.normal(size=(2, 4)),
                     rng.normal(size=2))
    rows, weights, lower, upper = [3, 2], [0.5, 2.0], -np.ones(4), np.ones(4)
    if change == "nan":
        buffer[7] = np.nan
    elif change == "inf":
        buffer[-1] = np.inf
    elif change == "huge":
        buffer[3] = 2e6
    elif change == "short":
        buffer = buffer[:-1].copy()
    elif change == "weight":
        weights = [0.5, -1.0]
    elif change == "nan weight":
        weights = [np.nan, 1.0]
    elif change == "crossed":
        lower[2] = 2.0
    elif change == "infinite bound":
        upper[0] = np.inf
    elif change == "rows":
        rows = [5, 0]
    elif change == "list":
        buffer = buffer.tolist()
    assert Problem.from_buffer(buffer, 4, rows, weights, ["a", "b"], 2, lower, upper) is None


@pytest.fixture(scope="module")
def panda():
    return load_robot({"kind": "panda", "ee_task": "pose"})


def _by_terms(robot, q, references, weights, ee_velocity, **bounds) -> Problem | str:
    """build_problem's problem term by term (the long way), or its error message."""
    try:
        jacobians = robot.point_jacobians(q)
        terms = tuple(Term(jacobians[p], v, weights.get(p, 1.0), p) for p, v in references.items())
        return Problem(terms, robot.ee_jacobian(q), ee_velocity, **bounds)
    except InvalidProblem as exc:
        return str(exc)


def _built(*args, **kwargs) -> Problem | str:
    try:
        return build_problem(*args, **kwargs)
    except InvalidProblem as exc:
        return str(exc)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(0, 4),
       bounded=st.sampled_from(["none", "both", "lower"]))
def test_build_problem_equals_the_term_by_term_problem(panda, seed: int, count: int,
                                                      bounded: str) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(panda.q_min, panda.q_max)
    points = [p for p in panda.control_points if p != panda.ee_point][:count]
    references = {p: rng.normal(size=3) for p in points}
    weights = {p: float(rng.uniform(0.1, 3.0)) for p in points}
    bounds = {"none": {}, "both": {"qdot_min": -np.ones(7), "qdot_max": np.ones(7)},
              "lower": {"qdot_min": -np.ones(7)}}[bounded]
    ee_velocity = rng.normal(size=6)
    fast = build_problem(panda, q, references, weights, ee_velocity, use_velocity_limits=False,
                         **bounds)
    # the model path's velocity box gives both sides: one left out is +inf (unbounded), not None
    given = dict(bounds, qdot_max=np.full(7, np.inf)) if bounded == "lower" else bounds
    _same(fast, _by_terms(panda, q, references, weights, ee_velocity, **given))
    assert fast.has_bounds == (bounded != "none")


@pytest.mark.parametrize("bad", ["nested velocity", "short velocity", "nan velocity",
                                 "negative weight", "text weight", "infinite bound",
                                 "short ee velocity"])
def test_build_problem_raises_what_the_term_by_term_problem_raises(panda, bad: str) -> None:
    q = np.zeros(7)
    references = {"panda_link4": [0.1, 0.0, 0.0], "panda_link5": [0.0, 0.1, 0.0]}
    weights: dict = {"panda_link4": 1.0}
    ee_velocity = [0.0] * 6
    bounds = {"qdot_min": -np.ones(7), "qdot_max": np.ones(7)}
    if bad == "nested velocity":
        references["panda_link4"] = [[0.1, 0.0, 0.0]]
    elif bad == "short velocity":
        references["panda_link4"] = [0.1, 0.0]
    elif bad == "nan velocity":
        references["panda_link5"] = [0.0, np.nan, 0.0]
    elif bad == "negative weight":
        weights["panda_link5"] = -1.0
    elif bad == "text weight":
        weights["panda_link5"] = "heavy"
    elif bad == "infinite bound":
        bounds["qdot_max"] = np.full(7, np.inf)
    elif bad == "short ee velocity":
        ee_velocity = [0.0] * 5
    built = _built(panda, q, references, weights, ee_velocity, use_velocity_limits=False,
                   **bounds)
    if bad == "infinite bound":   # valid: an unbounded side; built the long way
        _same(built, _by_terms(panda, q, references, weights, ee_velocity, **bounds))
        return
    assert isinstance(built, str), built
    if bad in ("negative weight", "text weight"):
        assert built.startswith("weights['panda_link5']"), built
    else:
        assert built == _by_terms(panda, q, references, weights, ee_velocity, **bounds)


def test_build_problem_leaves_the_callers_arrays_writable(panda) -> None:
    lower, upper, velocity = -np.ones(7), np.ones(7), np.array([0.1, 0.0, 0.0])
    problem = build_problem(panda, np.zeros(7), {"panda_link4": velocity}, {}, np.zeros(6),
                            qdot_min=lower, qdot_max=upper)
    assert lower.flags.writeable and upper.flags.writeable and velocity.flags.writeable
    assert not problem.qdot_min.flags.writeable and not problem.terms[0].velocity.flags.writeable


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # values past 1e154
@settings(max_examples=200, deadline=None)
@given(data=st.data(), dof=st.integers(1, 4), rows=st.lists(st.integers(1, 3), max_size=3),
       task=st.integers(1, 3), bounded=st.sampled_from(["none", "lower", "both"]))
def test_from_stacked_equals_the_term_by_term_problem_or_raises_the_same(data, dof, rows, task,
                                                                         bounded) -> None:
    from test_request_path import BOUND, VALUE, _outcome

    draw = data.draw
    total = sum(rows)
    values = lambda count: np.array(draw(st.lists(VALUE, min_size=count, max_size=count)))  # noqa: E731
    jacobian, velocity = values(total * dof).reshape(total, dof), values(total)
    ee, xd = values(task * dof).reshape(task, dof), values(task)
    weights = [draw(st.sampled_from([0.0, 1.0, 2.5, -1.0, np.nan, 2e6])) for _ in rows]
    bounds = {}
    if bounded != "none":
        bounds["qdot_min"] = np.array(draw(st.lists(BOUND, min_size=dof, max_size=dof)))
    if bounded == "both":
        bounds["qdot_max"] = np.array(draw(st.lists(BOUND, min_size=dof, max_size=dof)))
    points = [f"p{i}" for i in range(len(rows))]
    starts = np.cumsum([0, *rows])
    stacked = _outcome(lambda: Problem.from_stacked(jacobian, velocity, rows, weights, points,
                                                    ee, xd, **bounds))
    by_terms = _outcome(lambda: Problem(
        tuple(Term(jacobian[a:b], velocity[a:b], w, p)
              for a, b, w, p in zip(starts, starts[1:], weights, points)), ee, xd, **bounds))
    _same(stacked, by_terms)
    if not isinstance(stacked, str):
        assert [(t.point, t.weight) for t in stacked.terms] == [
            (t.point, t.weight) for t in by_terms.terms]
        assert jacobian.flags.writeable     # the caller's arrays are copied, not frozen


def _expected_sigmas(terms, ee_jacobian, ee_velocity, ee_weight):
    """Eqs. (9), (15) term by term (no stacking): ``Sigma1``, ``Sigma2`` of the reference terms and
    ``Sigma1^ = Sigma1 + 2 k_n J_n' J_n``, ``Sigma2^ = Sigma2 + 2 k_n J_n' Xd_n``."""
    dof = ee_jacobian.shape[1]
    sigma1, sigma2 = np.zeros((dof, dof)), np.zeros(dof)
    for term in terms:
        sigma1 += 2.0 * term.weight * term.jacobian.T @ term.jacobian
        sigma2 += 2.0 * term.weight * term.jacobian.T @ term.velocity
    hat1 = sigma1 + 2.0 * ee_weight * ee_jacobian.T @ ee_jacobian
    hat2 = sigma2 + 2.0 * ee_weight * ee_jacobian.T @ ee_velocity
    return sigma1, sigma2, hat1, hat2


def _close(got, want, name) -> None:
    assert got.shape == want.shape, name
    np.testing.assert_allclose(got, want, rtol=1e-12,
                               atol=1e-12 * max(1.0, np.abs(want).max(initial=0.0)), err_msg=name)


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dof=st.integers(1, 12), terms=st.integers(0, 5),
       task=st.integers(1, 3), zero_weight=st.booleans(), rows=st.booleans())
def test_formulate_in_two_products_equals_eqs_9_and_15(seed: int, dof: int, terms: int,
                                                       task: int, zero_weight: bool,
                                                       rows: bool) -> None:
    """formulate(problem) (the stacked rows, two products, sigma1/sigma2 derived when read) is
    ``P = Sigma1^``, ``q = -Sigma2^`` of Eqs. (9), (15) summed term by term, to rounding, with
    the problem's task, bounds and rows as they are; P exactly symmetric."""
    from qpredund.formulation import formulate
    from qpredund.kkt import EIGENVALUE_FLOOR

    rng = np.random.default_rng(seed)
    term_list = []
    for i in range(terms):
        r = int(rng.integers(1, 4))
        term_list.append(Term(rng.normal(size=(r, dof)), rng.normal(size=r),
                              0.0 if zero_weight and i == 0 else float(rng.uniform(0.1, 3.0))))
    extra: dict = {}
    if rows:
        extra = {"inequality_matrix": rng.normal(size=(2, dof)),
                 "inequality_bound": rng.uniform(0.1, 1.0, size=2),
                 "inequality_labels": ("a", "b")}
    problem = Problem(term_list, rng.normal(size=(task, dof)), rng.normal(size=task),
                      -np.ones(dof), np.ones(dof), ee_weight=float(rng.uniform(0.5, 2.0)),
                      **extra)
    qp = formulate(problem)
    sigma1, sigma2, hat1, hat2 = _expected_sigmas(problem.terms, problem.ee_jacobian,
                                                  problem.ee_velocity, problem.ee_weight)
    assert "_derivation" in vars(qp)
    _close(qp.P, hat1, "P")
    _close(qp.q, -hat2, "q")
    _close(qp.sigma1, sigma1, "sigma1")
    _close(qp.sigma2, sigma2, "sigma2")
    assert "_derivation" not in vars(qp)
    G = problem.inequality_matrix if rows else np.zeros((0, dof))
    h = problem.inequality_bound if rows else np.zeros(0)
    for name, want in (("A", problem.ee_jacobian), ("b", problem.ee_velocity),
                       ("lb", problem.lower_bounds()), ("ub", problem.upper_bounds()), ("G", G),
                       ("h", h), ("reference_jacobian", problem.reference_jacobian),
                       ("reference_velocity", problem.reference_velocity),
                       ("reference_weight", problem.reference_weight)):
        got = getattr(qp, name)
        assert got.shape == want.shape, name
        np.testing.assert_array_equal(got, want, err_msg=name)
    np.testing.assert_array_equal(qp.P, qp.P.T)
    assert qp.labels == problem.inequality_labels and qp.ee_weight == problem.ee_weight
    assert qp.eigenvalue_floor == EIGENVALUE_FLOOR and qp.relaxation is None


QP_FIELDS = ("P", "q", "sigma1", "sigma2", "A", "b", "lb", "ub", "G", "h", "reference_jacobian",
             "reference_velocity", "reference_weight")


def assert_same_qp(a, b) -> None:
    """Two QPs equal bit for bit (every array, the labels, the weights, the floor)."""
    for name in QP_FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        np.testing.assert_array_equal(x, y, err_msg=name)
    assert a.labels == b.labels and a.ee_weight == b.ee_weight
    assert a.eigenvalue_floor == b.eigenvalue_floor
    assert (a.relaxation is None) == (b.relaxation is None)
    if a.relaxation is not None:
        np.testing.assert_array_equal(a.relaxation, b.relaxation)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(0, 4), rows=st.booleans(),
       limited=st.booleans())
def test_formulate_of_a_step_is_formulate_of_its_problem_bit_for_bit(panda, seed: int,
                                                                     count: int, rows: bool,
                                                                     limited: bool) -> None:
    """A model-path Step and its raw-mode Problem (Problem.from_step) are one QP (the one
    assembly), and it is Eqs. (9), (15) of the step's terms and task, to rounding."""
    from qpredund.formulation import formulate
    from qpredund.limits import ConstraintOptions
    from qpredund.limits.given import GivenRows
    from qpredund.step import reference_terms, step_spec

    rng = np.random.default_rng(seed)
    q = rng.uniform(panda.q_min, panda.q_max)
    points = [p for p in panda.control_points if p != panda.ee_point][:count]
    references = {p: rng.normal(size=3) for p in points}
    weights = {p: float(rng.uniform(0.1, 3.0)) for p in points}
    spec = step_spec(panda, terms=reference_terms(references=references, weights=weights),
                     constraints=ConstraintOptions(collision=False, qddot_max=5.0)
                     if limited else None, ee_weight=float(rng.uniform(0.5, 2.0)))
    if rows:
        from dataclasses import replace

        given = GivenRows(rng.normal(size=(2, 7)), rng.uniform(0.1, 1.0, size=2), ("a", "b"))
        spec = replace(spec, limits=(spec.limits[0], given, *spec.limits[1:]))
    step = spec.at(q, rng.normal(size=6), qdot_previous=rng.normal(size=7) * 0.1)
    qp = formulate(step)
    problem = Problem.from_step(step)
    assert_same_qp(qp, formulate(problem))
    jacobian, velocity = step.equality
    sigma1, sigma2, hat1, hat2 = _expected_sigmas(step.reference_terms, jacobian, velocity,
                                                  step.ee_weight)
    _close(qp.P, hat1, "P")
    _close(qp.q, -hat2, "q")
    _close(qp.sigma1, sigma1, "sigma1")
    _close(qp.sigma2, sigma2, "sigma2")
    lower, upper, limit_rows = step.limit_rows
    np.testing.assert_array_equal(qp.lb, lower)
    np.testing.assert_array_equal(qp.ub, upper)
    np.testing.assert_array_equal(qp.G, limit_rows.matrix)
    np.testing.assert_array_equal(qp.h, limit_rows.bound)
    assert qp.labels == limit_rows.labels
    assert (qp.n_in > 0) == (rows or limited)
    if rows:
        assert qp.labels[:2] == ("a", "b")
    assert (qp.relaxation is not None) == limited
