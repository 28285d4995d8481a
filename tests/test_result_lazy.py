"""The controller's Result computes its derived fields on first read and stays a value."""

from __future__ import annotations

import copy
import pickle
import threading
from dataclasses import fields, replace

import numpy as np
import pytest

from qpredund import Controller, Problem, Result, Term
from qpredund.controller import _active_bounds, _active_inequalities
from qpredund.formulation import formulate

DERIVED = ("message", "ee_residual", "cost", "active_bounds", "active_constraints")


def _problems() -> list[Problem]:
    rng = np.random.default_rng(3)
    free = Problem([Term(rng.normal(size=(3, 5)), rng.normal(size=3))], rng.normal(size=(2, 5)),
                   rng.normal(size=2) * 0.1, -10.0 * np.ones(5), 10.0 * np.ones(5))
    binding = Problem([Term(np.eye(5), [50.0, -50.0, 50.0, -50.0, 0.0])], np.ones((1, 5)), [0.3],
                      -np.ones(5), np.ones(5))
    rows = Problem([Term(np.eye(3), [1.0, -2.0, 0.5])], np.array([[1.0, 1.0, 0.0]]), [0.2],
                   inequality_matrix=np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]]),
                   inequality_bound=np.array([0.05, 10.0]), inequality_labels=("a", "b"))
    unbounded = Problem([Term(np.eye(3), [1.0, -2.0, 0.5])], np.array([[1.0, 1.0, 0.0]]), [0.2])
    return [free, binding, rows, unbounded]


def _eager(result: Result, problem: Problem) -> dict[str, object]:
    """The derived fields computed here from ``qdot`` (what the controller computed eagerly)."""
    qp = formulate(problem)
    qdot = result.qdot
    assert qdot is not None
    task_error = qp.A @ qdot - result.task_scale * qp.b
    at, beyond = _active_bounds(qp, qdot) if problem.has_bounds else ((), ())
    return {"ee_residual": float(np.sqrt(task_error @ task_error)),
            "cost": qp.reference_cost(qdot), "active_bounds": at, "beyond": beyond,
            "active_constraints": _active_inequalities(qp, qdot, result.acceleration_relaxation)}


@pytest.mark.parametrize("method, solver", [("qp", "daqp"), ("qp", "osqp"),
                                            ("closed-form", "daqp")])
def test_derived_fields_are_computed_on_first_read_with_the_eager_values(
        method: str, solver: str) -> None:
    for problem in _problems():
        result = Controller(method, solver).solve(problem)
        assert result.qdot is not None
        assert "_derivation" in vars(result)
        assert not {"ee_residual", "cost", "active_bounds", "active_constraints"} & set(vars(result))
        expected = _eager(result, problem)
        assert result.cost == pytest.approx(expected["cost"], rel=1e-12, abs=1e-15)
        assert "_derivation" not in vars(result)            # one read computed them all
        assert result.ee_residual == pytest.approx(expected["ee_residual"], abs=1e-12)
        assert result.active_bounds == expected["active_bounds"]
        assert result.active_constraints == expected["active_constraints"]
        if method == "closed-form" and expected["beyond"]:
            assert result.message.startswith(f"{len(expected['beyond'])} joint(s) beyond")
            assert str(list(expected["beyond"])) in result.message


def test_the_binding_problem_lists_its_bounds_and_the_closed_form_names_joints_beyond() -> None:
    binding = _problems()[1]
    qp_result = Controller("qp", "daqp").solve(binding)
    assert qp_result.active_bounds                         # the references push every joint out
    closed = Controller("closed-form").solve(binding)
    assert "beyond their velocity bounds" in closed.message
    rows = Controller("qp", "daqp").solve(_problems()[2])
    assert rows.active_constraints == ("a",)


def _values(result: Result) -> str:
    """Every field but the wall time, as text (arrays compared by value)."""
    return repr([(f.name, getattr(result, f.name)) for f in fields(result)
                 if f.name != "solve_time_s"])


def test_a_lazy_result_is_a_value_equal_in_repr_pickle_copy_and_replace() -> None:
    for problem in _problems():
        solved = [Controller("qp", "daqp").solve(problem) for _ in range(6)]
        text = _values(solved[0])
        assert repr(solved[1]).startswith("Result(qdot=")     # repr reads every field
        assert "_derivation" not in vars(solved[1])
        assert _values(solved[1]) == text
        assert _values(pickle.loads(pickle.dumps(solved[2]))) == text
        assert _values(copy.copy(solved[3])) == text
        assert _values(copy.deepcopy(solved[4])) == text
        again = replace(solved[5])                    # __init__ with every field read
        assert _values(again) == text
        assert set(vars(again)) == {f.name for f in fields(Result)}
        assert "_derivation" not in vars(pickle.loads(pickle.dumps(Controller().solve(problem))))
        same = solved[0]
        assert same == same                           # the dataclass __eq__ reads every field


def test_results_built_by_hand_keep_their_defaults_and_given_values() -> None:
    from qpredund.result import Method, Status

    plain = Result(qdot=None, status=Status.INFEASIBLE, method=Method.QP, solver=None)
    assert (plain.message, plain.cost, plain.ee_residual, plain.active_bounds,
            plain.active_constraints) == ("", 0.0, 0.0, (), ())
    given = Result(qdot=np.zeros(2), status=Status.OK, method=Method.QP, solver=None,
                   message="m", cost=2.0, active_bounds=(1,))
    assert (given.message, given.cost, given.active_bounds) == ("m", 2.0, (1,))
    with pytest.raises(AttributeError):
        given.cost = 3.0   # type: ignore[misc]   # still frozen
    lazy = Controller().solve(_problems()[0])
    with pytest.raises(AttributeError):
        lazy.cost = 3.0   # type: ignore[misc]


def test_threads_reading_one_lazy_result_at_once_see_the_same_fields() -> None:
    problem = _problems()[1]
    for _ in range(20):
        result = Controller("qp", "daqp").solve(problem)
        seen: list[tuple[object, ...]] = []
        barrier = threading.Barrier(4)

        def read(result: Result = result, barrier: threading.Barrier = barrier,
                 seen: list[tuple[object, ...]] = seen) -> None:
            barrier.wait()
            seen.append(tuple(getattr(result, name) for name in reversed(DERIVED)))

        threads = [threading.Thread(target=read) for _ in range(4)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=10)
        assert len(seen) == 4 and len(set(seen)) == 1
