"""The lean request path: the certified fast path of Problem validation agrees with the per-field
checks, the service routes cheap requests inline and expensive ones to workers, and a slow request
on a key does not hold up a fast client on the same key (ordering and counts, never times)."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qpredund import InvalidProblem, Problem, Term
from qpredund.bench import headofline
from qpredund.client import Client
from qpredund.arrays import MAX_BOUND, MAX_MAGNITUDE
from qpredund.service.routing import CostModel
from qpredund.wire import pb, request_from_problem

from service_fixtures import start_server

# -- Problem: the certified path accepts exactly what the per-field checks accept -------------

EDGE = st.sampled_from([0.0, -0.0, 1.0, -1e-300, MAX_MAGNITUDE, -MAX_MAGNITUDE,
                        np.nextafter(MAX_MAGNITUDE, np.inf), 3e5, 1e154, 1e200, np.inf, -np.inf,
                        np.nan])
VALUE = st.one_of(st.floats(-2.0, 2.0), EDGE)
BOUND = st.one_of(st.floats(-3.0, 3.0), st.sampled_from(
    [MAX_BOUND, -MAX_BOUND, np.nextafter(MAX_BOUND, np.inf), np.inf, -np.inf, np.nan, 1e12]))


def _outcome(make):
    try:
        return make()
    except InvalidProblem as exc:
        return str(exc)


def _slow(cls, **fields):
    """The object as the per-field checks alone build it (the reference: no shortcut taken)."""
    from unittest import mock

    import qpredund.problem as module

    obj = object.__new__(cls)
    for name, value in fields.items():
        object.__setattr__(obj, name, value)
    if cls is Problem:
        object.__setattr__(obj, "terms", tuple(obj.terms))
        object.__setattr__(obj, "inequality_labels", tuple(obj.inequality_labels))
    with mock.patch.object(module, "_certified", lambda *arrays, **limit: False):
        obj._check_fields()
    return obj


def _same(a, b) -> None:
    if isinstance(a, str) or isinstance(b, str):
        assert a == b
        return
    for name in ("ee_jacobian", "ee_velocity", "qdot_min", "qdot_max", "inequality_matrix",
                 "inequality_bound", "reference_jacobian", "reference_velocity",
                 "reference_weight"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            np.testing.assert_array_equal(x, y)
            assert x.dtype == np.float64 and not x.flags.writeable, name
    assert a.ee_weight == b.ee_weight and a.inequality_labels == b.inequality_labels
    assert len(a.terms) == len(b.terms)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")  # values past 1e154
@settings(max_examples=300, deadline=None)
@given(data=st.data(), dof=st.integers(1, 4), rows=st.integers(1, 3), terms=st.integers(0, 3),
       bounds=st.sampled_from(["none", "lower", "upper", "both"]), rows_in=st.integers(0, 2))
def test_certified_problem_equals_the_field_by_field_checks(data, dof, rows, terms, bounds,
                                                            rows_in):
    draw = data.draw
    matrix = lambda r: np.array(draw(st.lists(VALUE, min_size=r * dof, max_size=r * dof))
                                ).reshape(r, dof)
    vector = lambda n, elements=VALUE: draw(st.lists(elements, min_size=n, max_size=n))
    term_list = []
    for _ in range(terms):
        fields = dict(jacobian=matrix(rows), velocity=vector(rows), weight=draw(VALUE), point="p")
        fast = _outcome(lambda: Term(**fields))
        _same_term = _outcome(lambda: _slow(Term, **fields))
        if isinstance(fast, str) or isinstance(_same_term, str):
            assert fast == _same_term
            return
        np.testing.assert_array_equal(fast.jacobian, _same_term.jacobian)
        np.testing.assert_array_equal(fast.velocity, _same_term.velocity)
        assert fast.weight == _same_term.weight
        term_list.append(fast)
    fields = dict(terms=tuple(term_list), ee_jacobian=matrix(rows), ee_velocity=vector(rows),
                  qdot_min=vector(dof, BOUND) if bounds in ("lower", "both") else None,
                  qdot_max=vector(dof, BOUND) if bounds in ("upper", "both") else None,
                  ee_weight=draw(VALUE), inequality_matrix=matrix(rows_in) if rows_in else None,
                  inequality_bound=vector(rows_in, BOUND) if rows_in else None,
                  inequality_labels=tuple(f"r{i}" for i in range(rows_in)))
    _same(_outcome(lambda: Problem(**fields)), _outcome(lambda: _slow(Problem, **fields)))


def test_problem_reads_an_iterator_of_terms_once() -> None:
    term = Term(np.eye(2), [0.1, 0.2])
    problem = Problem(iter([term, term]), np.eye(2), [0.0, 0.0])
    assert len(problem.terms) == 2 and problem.reference_jacobian.shape == (4, 2)


# -- routing -----------------------------------------------------------------------------------

def test_cost_model_learns_per_key_and_size_class() -> None:
    costs = CostModel(budget_s=1e-3, max_inline_bytes=1000)
    assert costs.inline("k", 900) and not costs.inline("k", 5000)  # unseen: by size
    costs.record("k", 900, 5e-2)                                     # one outlier (a set-up)
    assert costs.inline("k", 900)
    costs.record("k", 900, 5e-3)                                     # slow twice: to the workers
    assert not costs.inline("k", 900) and costs.inline("other", 900)
    for _ in range(3):
        costs.record("k", 900, 1e-4)                                 # ... then cheap again
    assert costs.inline("k", 900)
    for _ in range(2):
        costs.record("k", 5000, 1e-4)
    assert not costs.inline("k", 5000)                               # large: three cheap needed
    costs.record("k", 5000, 1e-4)
    assert costs.inline("k", 5000)


# -- a slow request beside a fast one on the same key ------------------------------------------

def _fast_problem() -> Problem:
    jacobian = np.array([[1.0, 0.5, 0.2], [0.0, 1.0, 0.4]])
    return Problem([Term(np.array([[1.0, 0.0, 0.0]]), [0.05], 0.5)], jacobian, [0.1, 0.0],
                   qdot_min=-np.ones(3), qdot_max=np.ones(3))


@pytest.mark.timeout(240)
def test_a_fast_client_keeps_being_answered_while_a_slow_request_runs_on_the_same_key():
    """One worker. The slow client sends large raw requests (to the workers) in a loop; the fast
    client sends 3-DoF requests on the same key. With every request behind one queue (the
    previous design) a fast request waits for the slow one ahead of it: at most one fast reply
    per slow request. Here the fast ones are solved on the queryable's thread and keep coming."""
    slow_payload = headofline.slow_payload()
    assert len(slow_payload) > 32 * 1024
    events: list[str] = []
    lock = threading.Lock()
    done = threading.Event()
    errors: list[BaseException] = []
    server = start_server("--workers", "1")
    try:
        with Client(connect=[server.endpoint], timeout=60.0, client_id="fast") as fast, \
                Client(connect=[server.endpoint], timeout=60.0) as slow:
            assert fast.solve(_fast_problem()).status == pb.STATUS_OK
            slow.solve_bytes("qpredund/solve", slow_payload)  # the workspace set up once

            def slow_loop() -> None:
                try:
                    for _ in range(4):
                        with lock:
                            events.append("slow-sent")
                        response = slow.solve_bytes("qpredund/solve", slow_payload)
                        assert response.status in (pb.STATUS_OK, pb.STATUS_SCALED,
                                                   pb.STATUS_INFEASIBLE), response.message
                        with lock:
                            events.append("slow-done")
                except BaseException as exc:  # noqa: BLE001 - reported by the main thread
                    errors.append(exc)
                finally:
                    done.set()

            def fast_loop() -> None:
                try:
                    for _ in range(100_000):
                        if done.is_set():
                            return
                        assert fast.solve(_fast_problem()).status == pb.STATUS_OK
                        with lock:
                            events.append("fast")
                except BaseException as exc:  # noqa: BLE001
                    errors.append(exc)

            threads = [threading.Thread(target=slow_loop), threading.Thread(target=fast_loop)]
            for thread in threads:
                thread.start()
            for thread in threads:
                thread.join(200)
            assert not errors, errors
    finally:
        server.stop()
    # fast replies while a slow request was in flight, per slow request
    during, inside, count = [], False, 0
    for event in events:
        if event == "slow-sent":
            inside, count = True, 0
        elif event == "slow-done":
            during.append(count)
            inside = False
        elif inside:
            count += 1
    assert len(during) == 4, events
    # Three of the four slow requests had fast replies beside them (head-of-line blocking is
    # bounded); one may miss them when the shared machine deschedules the fast client.
    assert sorted(during)[1] >= 3, during


# -- the wire: the gathered path equals the field-by-field one, for any message --------------

def _wire_outcome(build, request):
    from qpredund.errors import InvalidProblem as Invalid

    try:
        return build(request)
    except Invalid as exc:
        return f"{type(exc).__name__}: {exc}"


def _assert_same_wire(payload: bytes) -> None:
    from qpredund.wire import _problem_field_by_field, parse_request, problem_from_request

    try:
        request = parse_request(payload)
    except InvalidProblem:
        return
    _same(_wire_outcome(problem_from_request, request),
          _wire_outcome(_problem_field_by_field, request))


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning",
                            "ignore:invalid value encountered:RuntimeWarning")
@settings(max_examples=400, deadline=None)
@given(case=st.one_of(__import__("test_reliability").wrong_requests(),
                      __import__("test_reliability").mutated_bytes()))
def test_gathered_request_path_equals_the_field_by_field_one(case):
    _mode, payload = case
    _assert_same_wire(payload)


def test_gathered_request_path_on_the_shared_vectors():
    from pathlib import Path

    payloads = sorted((Path(__file__).parent / "vectors").glob("solve_request_*.bin"))
    assert payloads
    for path in payloads:
        _assert_same_wire(path.read_bytes())


def test_from_stacked_equals_term_by_term_and_raises_the_same() -> None:
    rng = np.random.default_rng(3)
    jacobian, velocity = rng.normal(size=(5, 4)), rng.normal(size=5)
    ee, xd = rng.normal(size=(2, 4)), rng.normal(size=2)
    by_terms = Problem((Term(jacobian[:3], velocity[:3], 0.5, "a"),
                        Term(jacobian[3:], velocity[3:], 2.0, "b")), ee, xd,
                       qdot_min=-np.ones(4), qdot_max=np.ones(4))
    stacked = Problem.from_stacked(jacobian, velocity, [3, 2], [0.5, 2.0], ["a", "b"], ee, xd,
                                   qdot_min=-np.ones(4), qdot_max=np.ones(4))
    _same(stacked, by_terms)
    assert [t.point for t in stacked.terms] == ["a", "b"] and stacked.terms[1].weight == 2.0
    np.testing.assert_array_equal(stacked.terms[1].jacobian, jacobian[3:])
    jacobian[4, 1] = np.nan
    with pytest.raises(InvalidProblem, match=r"term 'b'.jacobian: non-finite value nan at \(1, 1\)"):
        Problem.from_stacked(jacobian, velocity, [3, 2], [0.5, 2.0], ["a", "b"], ee, xd)
    with pytest.raises(InvalidProblem, match="expected sum"):
        Problem.from_stacked(jacobian, velocity, [3, 3], [0.5, 2.0], ["a", "b"], ee, xd)


def test_inline_budget_is_configurable_and_checked() -> None:
    from qpredund.service.config import ConfigError, ServeConfig, parse_config

    assert ServeConfig().inline_budget_ms == 2.0
    assert parse_config({"inline_budget_ms": 0}).inline_budget_ms == 0
    for bad in (-1.0, float("nan"), "fast", True):
        with pytest.raises(ConfigError, match="inline_budget_ms"):
            ServeConfig(inline_budget_ms=bad)
    assert not CostModel(budget_s=0.0).inline("k", 10)  # 0: everything to the workers


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 2 * MAX_MAGNITUDE, None])
def test_large_arrays_are_certified_the_same_way(bad) -> None:
    """Over 8192 values the certification uses max/min instead of one dot product."""
    rng = np.random.default_rng(5)
    matrix = rng.normal(size=(200, 50))
    if bad is not None:
        matrix[150, 7] = bad
    fields = dict(terms=(), ee_jacobian=np.ones((1, 50)), ee_velocity=[0.1],
                  inequality_matrix=matrix, inequality_bound=np.ones(200))
    _same(_outcome(lambda: Problem(**fields)), _outcome(lambda: _slow(Problem, **fields)))
    if bad is not None:
        assert "inequality_matrix" in _outcome(lambda: Problem(**fields))


def test_a_constructor_field_the_certification_does_not_know_goes_the_long_way(monkeypatch):
    """A field added to Problem later must not slip past validation through the fast path."""
    import qpredund.problem as module

    monkeypatch.setattr(module, "_OTHER_FIELDS", (("ee_weight", 1.0),))
    calls = []
    original = Problem._check_fields
    monkeypatch.setattr(Problem, "_check_fields", lambda self: calls.append(1) or original(self))
    Problem([], np.eye(2), [0.0, 0.0], ee_weight=2.0)
    assert calls == [1]


# -- the stage trace (serve --trace-stages): every solve query, in order, on both paths ----------

@pytest.mark.timeout(120)
@pytest.mark.parametrize("budget_ms", ["2", "0"])  # inline on the queryable's thread / workers
def test_the_stage_trace_records_each_query_in_order(tmp_path, budget_ms):
    from qpredund.service import trace

    path = tmp_path / "stages.json"
    server = start_server("--inline-budget-ms", budget_ms, "--trace-stages", str(path))
    try:
        with Client(connect=[server.endpoint], timeout=30.0, client_id="traced") as client:
            for _ in range(5):
                assert client.solve(_fast_problem()).status == pb.STATUS_OK
            with pytest.raises(Exception):  # an invalid request is traced too (no normal reply)
                client.solve_bytes("qpredund/solve", b"\xff\xff")
    finally:
        assert server.stop() == 0
    # appended once finalised: a worker may finish a query after the client, answered, sent the
    # next one to the other worker, so the file's order is the arrival order only nearly
    records = sorted(trace.read(path), key=lambda r: r["arrived"])
    assert len(records) == 6
    for record in records:
        assert (0 < record["arrived"] <= record["handler_start"] <= record["handler_end"]
                <= record["finalized"]), record
        assert record["handler_cpu_ns"] >= 0 and record["inline"] == (budget_ms != "0")
    assert all(r["handler_end"] <= r["replied"] <= r["finalized"] for r in records[:5])
    assert records[5]["replied"] == 0  # no normal reply: reply_err
