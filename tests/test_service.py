"""Integration tests of ``qpredund serve``: real servers on free loopback ports, scouting off.

Every server is stopped through its own PID (see service_fixtures.py); every wait is bounded.
"""

from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import threading
from pathlib import Path
import time

import numpy as np
import pytest
import zenoh

from qpredund import Controller, Problem, Term
from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.client import (Client, ServiceError, ServiceTimeout, ServiceUnavailable,
                             model_request)
from qpredund.errors import InvalidRequest
from qpredund.examples import PAPER_THETA0, paper_example
from qpredund.robots import load_robot
from qpredund.step import build_problem
from qpredund.wire import MAX_REQUEST_BYTES, request_from_problem

from service_fixtures import free_port, service_server, start_server  # noqa: F401

PANDA_Q = [0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8]
PLANAR_REFS = {"link1": [-0.02, 0.0], "link2": [-0.02, 0.01]}


@pytest.fixture(scope="module")
def client(service_server) -> Client:
    with Client(connect=[service_server.endpoint], timeout=5.0) as client:
        yield client


def _raw(client: Client, payload: bytes, key: str = "qpredund/solve") -> pb.SolveResponse:
    return client.solve_bytes(key, payload)


# -- the normal replies ----------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["qp", "closed-form", "closed-form-particular",
                                    "moore-penrose", "moore-penrose-particular"])
def test_raw_mode_matches_a_local_solve(client, method):
    problem = paper_example(qdot_limit=0.12)
    response = client.solve(problem, method=method)
    expected = Controller(method).solve(problem)
    assert pb.Status.Name(response.status) == f"STATUS_{expected.status.name}"
    assert np.allclose(response.qdot, expected.qdot, atol=1e-8)
    assert list(response.active_bounds) == list(expected.active_bounds)


def test_raw_mode_scaled_and_infeasible_are_normal_replies(client):
    problem = paper_example(qdot_limit=0.03)
    scaled = client.solve(problem)
    assert scaled.status == pb.STATUS_SCALED and 0 < scaled.task_scale < 1
    assert np.max(np.abs(scaled.qdot)) <= 0.03 + 1e-9
    strict = client.solve(problem, strict=True, solver="proxsuite")
    assert strict.status == pb.STATUS_INFEASIBLE and len(strict.qdot) == 0
    checked = client.solve(paper_example(), cross_check=True)
    assert checked.cross_check_max_diff <= 1e-6


def test_model_mode_planar_matches_a_local_solve(client):
    robot = load_robot({"kind": "planar", "link_lengths": [1, 1, 1]})
    request = model_request("planar3", PAPER_THETA0, [0.1, 0.0], PLANAR_REFS, {"link2": 0.5},
                            seq=41)
    response = client.solve(request)
    assert response.status == pb.STATUS_OK and response.seq == 41
    problem = build_problem(robot, PAPER_THETA0, PLANAR_REFS, {"link2": 0.5}, [0.1, 0.0])
    assert np.allclose(response.qdot, Controller().solve(problem).qdot, atol=1e-8)


def test_model_mode_panda_uses_the_robot_limits(client):
    robot = load_robot({"kind": "panda"})
    refs = {"panda_link4": [0.05, 0.0, 0.0]}
    response = client.solve(model_request("panda", PANDA_Q, [0.1, 0.0, 0.05], refs))
    problem = build_problem(robot, PANDA_Q, refs, {}, [0.1, 0.0, 0.05])
    assert response.status == pb.STATUS_OK
    assert np.allclose(response.qdot, Controller().solve(problem).qdot, atol=1e-7)
    fast = client.solve(model_request("panda", PANDA_Q, [20.0, 0.0, 0.0]))
    assert fast.status == pb.STATUS_SCALED
    assert np.all(np.abs(fast.qdot) <= np.asarray(robot.qdot_max) + 1e-9)


def test_info(client):
    planar = client.info("planar3")
    assert planar.name == "planar3" and planar.dof == 3 and planar.ee_task_size == 2
    assert list(planar.control_points) == ["link1", "link2", "link3", "ee"]
    assert planar.ee_point == "ee" and len(planar.qdot_max) == 3
    panda = client.info("panda")
    assert panda.dof == 7 and panda.ee_task_size == 3 and len(panda.joint_names) == 7
    assert all(lo < hi for lo, hi in zip(panda.q_min, panda.q_max))


def test_liveliness_token(client):
    assert len(client.servers()) == 1


def test_client_id_sessions_give_the_same_answers(client):
    problem = paper_example(qdot_limit=0.12)
    plain = client.solve(problem)
    for client_id in ("arm-a", "arm-b", "arm-a"):
        assert np.allclose(client.solve(problem, client_id=client_id).qdot, plain.qdot, atol=1e-8)
    request = model_request("planar3", PAPER_THETA0, [0.1, 0.0], PLANAR_REFS, client_id="arm-a")
    assert client.solve(request).status == pb.STATUS_OK


# -- bad input: every kind is an error reply naming the field, and the server goes on --------------

def _good_request() -> pb.SolveRequest:
    return request_from_problem(paper_example(qdot_limit=0.12), seq=77)


def _mutated(mutate) -> bytes:
    request = _good_request()
    mutate(request)
    return request.SerializeToString()


BAD_RAW = {
    "unparseable bytes": (b"\xff\xff\xff\xff", "payload: not a qpredund.v1.SolveRequest"),
    "empty payload": (b"", "payload: empty"),
    "wrong ee_velocity size": (_mutated(lambda r: r.ee_velocity.append(0.0)), "ee_velocity"),
    "wrong term velocity size": (_mutated(lambda r: r.terms[0].velocity.append(0.0)),
                                 "velocity"),
    "wrong term columns": (_mutated(lambda r: (r.terms[0].jacobian.data.extend([0, 0]),
                                               setattr(r.terms[0].jacobian, "cols", 4))),
                           "terms[0].jacobian"),
    "rows*cols != len(data)": (_mutated(lambda r: r.ee_jacobian.data.pop()),
                               "ee_jacobian: rows * cols"),
    "NaN": (_mutated(lambda r: r.ee_jacobian.data.__setitem__(0, math.nan)), "ee_jacobian"),
    "inf": (_mutated(lambda r: r.terms[0].velocity.__setitem__(1, math.inf)), "velocity[1]"),
    "negative weight": (_mutated(lambda r: setattr(r.terms[1], "weight", -0.5)), "weight"),
    "negative ee_weight": (_mutated(lambda r: setattr(r, "ee_weight", -1.0)), "ee_weight"),
    "min > max": (_mutated(lambda r: r.qdot_min.__setitem__(1, 0.5)), "qdot_min[1]"),
    "bounds of the wrong size": (_mutated(lambda r: r.qdot_max.append(1.0)), "qdot_max"),
    "too large": (b"\x0a" + b"\x00" * (MAX_REQUEST_BYTES + 16), "exceed the limit"),
    "too many DoF": (_mutated(lambda r: r.qdot_max.extend([1.0] * 600)), "qdot_max"),
    "missing ee_jacobian": (_mutated(lambda r: r.ClearField("ee_jacobian")), "ee_jacobian"),
    "q on the raw key": (_mutated(lambda r: r.q.extend([0.0, 0.0, 0.0])), "q:"),
    "robot on the raw key": (_mutated(lambda r: setattr(r, "robot", "planar3")), "robot"),
    "unknown method": (_mutated(lambda r: setattr(r, "method", 99)), "method"),
}


@pytest.mark.parametrize("kind", list(BAD_RAW))
def test_bad_raw_requests_are_error_replies(client, kind):
    payload, field = BAD_RAW[kind]
    with pytest.raises(ServiceError) as caught:
        _raw(client, payload)
    assert caught.value.status == pb.STATUS_INVALID_REQUEST
    assert field in caught.value.message, caught.value.message
    if payload[:1] != b"\xff" and payload and len(payload) < MAX_REQUEST_BYTES:
        assert caught.value.response.seq == 77  # seq is echoed on error replies too
    assert client.solve(paper_example()).status == pb.STATUS_OK  # the server goes on


BAD_MODEL = {
    "unknown point": ({"references": {"elbow": [0.0, 0.0]}}, "terms[0].point: unknown control point"),
    "wrong q size": ({"q": [0.0, 0.0]}, "q: has 2 values, expected 3"),
    "NaN in q": ({"q": [math.nan, 0.0, 0.0]}, "q[0]"),
    "wrong ee_velocity size": ({"ee_velocity": [0.1, 0.0, 0.0]}, "ee_velocity"),
    "negative weight": ({"weights": {"link1": -1.0}}, "terms[0].weight"),
    "min > max": ({"qdot_min": [0.0, 0.2, 0.0], "qdot_max": [0.1, 0.1, 0.1]}, "qdot_min[1]"),
}


@pytest.mark.parametrize("kind", list(BAD_MODEL))
def test_bad_model_requests_are_error_replies(client, kind):
    changes, field = BAD_MODEL[kind]
    arguments = {"q": PAPER_THETA0, "ee_velocity": [0.1, 0.0], "references": PLANAR_REFS,
                 **changes}
    try:
        request = model_request("planar3", **arguments)
    except InvalidRequest as exc:  # model_request validates first; the server must as well
        assert CLIENT_FIELD.get(kind, field) in str(exc), str(exc)
        request = _unchecked_model_request("planar3", **arguments)
    with pytest.raises(ServiceError) as caught:
        client.solve(request)
    assert caught.value.status == pb.STATUS_INVALID_REQUEST
    assert field in caught.value.message, caught.value.message


#: Where model_request's own message names the argument differently from the wire field.
CLIENT_FIELD = {"negative weight": "weights['link1']"}


def _unchecked_model_request(robot, q, ee_velocity, references=None, weights=None, *,
                             qdot_min=None, qdot_max=None) -> pb.SolveRequest:
    """A model-mode request written field by field, without model_request's checks."""
    request = pb.SolveRequest(robot=robot, q=list(q), ee_velocity=list(ee_velocity))
    for point, velocity in (references or {}).items():
        request.terms.add(point=point, velocity=list(velocity),
                          weight=(weights or {}).get(point, 1.0))
    if qdot_min is not None:
        request.qdot_min[:] = list(qdot_min)
    if qdot_max is not None:
        request.qdot_max[:] = list(qdot_max)
    return request


def test_unknown_robot_is_an_error_reply(client):
    with pytest.raises(ServiceError, match="unknown robot 'nosuch'.*planar3, panda"):
        client.solve(model_request("nosuch", [0.0], [0.0]))
    with pytest.raises(ServiceError, match="unknown robot 'nosuch'"):
        client.info("nosuch")
    with pytest.raises(ServiceError, match="not a service key"):
        client.solve_bytes("qpredund/robots/planar3/bogus", b"")


def test_robot_names_are_key_chunks(client):
    from qpredund.errors import InvalidRequest
    for name in ("*", "a/b", "**", "x$"):
        with pytest.raises(InvalidRequest, match="not a robot name"):
            client.info(name)
        with pytest.raises(InvalidRequest, match="not a robot name"):
            client.solve(model_request(name, [0.0], [0.0]))


def test_jacobian_in_model_mode_is_an_error_reply(client):
    request = model_request("planar3", PAPER_THETA0, [0.1, 0.0], PLANAR_REFS)
    request.terms[0].jacobian.rows, request.terms[0].jacobian.cols = 2, 3
    request.terms[0].jacobian.data.extend([0.0] * 6)
    with pytest.raises(ServiceError, match=r"terms\[0\].jacobian"):
        client.solve(request)


def test_garbage_floods_do_not_wedge_the_server(client):
    rng = np.random.default_rng(3)
    for size in rng.integers(1, 2000, size=60):
        try:
            _raw(client, rng.bytes(int(size)))
        except ServiceError as error:
            assert error.status == pb.STATUS_INVALID_REQUEST
    assert client.solve(paper_example()).status == pb.STATUS_OK


# -- concurrency -----------------------------------------------------------------------------------

def test_concurrent_clients_get_their_own_replies(service_server):
    errors: list[BaseException] = []
    limits = [0.05 + 0.01 * k for k in range(6)]
    expected = {k: Controller().solve(paper_example(qdot_limit=v)).qdot for k, v in enumerate(limits)}

    def run(index: int) -> None:
        try:
            with Client(connect=[service_server.endpoint], timeout=10.0) as client:
                for step in range(25):
                    k = (index + step) % len(limits)
                    request = request_from_problem(paper_example(qdot_limit=limits[k]),
                                                   seq=index * 1000 + step,
                                                   client_id=f"c{index}" if index % 2 else "")
                    response = client.solve(request)  # raises ProtocolError on a foreign seq
                    assert response.seq == index * 1000 + step
                    assert np.allclose(response.qdot, expected[k], atol=1e-8)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(5)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert not any(thread.is_alive() for thread in threads)
    assert not errors, errors


def test_one_client_shared_by_threads(client):
    results: dict[int, int] = {}

    def run(index: int) -> None:
        for step in range(20):
            seq = 5000 + index * 100 + step
            request = request_from_problem(paper_example(), seq=seq)
            results[seq] = client.solve(request).seq

    threads = [threading.Thread(target=run, args=(i,)) for i in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    assert len(results) == 80 and all(k == v for k, v in results.items())


# -- the client's failures -------------------------------------------------------------------------

def test_no_server_on_a_key_is_unavailable(service_server):
    with Client(connect=[service_server.endpoint], prefix="elsewhere", timeout=2.0) as client:
        with pytest.raises(ServiceUnavailable, match="no server answered"):
            client.solve(paper_example())


def test_a_silent_server_is_a_timeout():
    port = free_port()
    config = zenoh.Config()
    config.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    config.insert_json5("scouting/multicast/enabled", "false")
    held: list = []
    with zenoh.open(config) as session:
        queryable = session.declare_queryable("slow/solve", held.append, complete=True)
        with Client(connect=[f"tcp/127.0.0.1:{port}"], prefix="slow", timeout=0.3) as client:
            with pytest.raises(ServiceTimeout, match="no reply within 0.3 s"):
                client.solve(paper_example())
        assert len(held) == 2  # tried twice
        for query in held:
            query.drop()
        queryable.undeclare()


def test_no_endpoint_is_unavailable():
    with pytest.raises(ServiceUnavailable, match="cannot open"):
        Client(connect=[f"tcp/127.0.0.1:{free_port()}"])


# -- replicas, configuration, command line ---------------------------------------------------------

def test_replicas_answer_once_and_unknown_robots_do_not_shadow(tmp_path):
    only_planar = tmp_path / "planar.toml"
    only_planar.write_text('[[robots]]\nname = "planar3"\nkind = "planar"\n'
                           'link_lengths = [1.0, 1.0, 1.0]\n')
    with start_server() as both:
        with start_server("--connect", both.endpoint, config=only_planar) as planar:
            # complete=True: a querier that sees both replicas gets one answer (default target)
            with Client(connect=[both.endpoint, planar.endpoint], mode="peer",
                        timeout=5.0) as peer:
                for _ in range(50):
                    if len(peer.servers()) == 2:
                        break
                    time.sleep(0.1)
                assert len(peer.servers()) == 2
                payload = _good_request().SerializeToString()
                for _ in range(5):
                    replies = list(peer._session.get(
                        "qpredund/solve", payload=payload, timeout=5.0,
                        consolidation=zenoh.ConsolidationMode.NONE))
                    assert len(replies) == 1 and replies[0].ok is not None
            # a client attached to the replica without panda still gets panda's answers: that
            # replica's "unknown robot" error reply never wins over the other's normal reply
            with Client(connect=[planar.endpoint], timeout=5.0) as client:
                for _ in range(50):
                    if len(client.servers()) == 2:
                        break
                    time.sleep(0.1)
                for _ in range(10):
                    assert client.info("panda").dof == 7
                    reply = client.solve(model_request("panda", PANDA_Q, [0.1, 0.0, 0.0]))
                    assert reply.status == pb.STATUS_OK


def test_config_file_robots_and_defaults(tmp_path):
    path = tmp_path / "serve.toml"
    path.write_text('prefix = "lab"\n[defaults]\nmethod = "closed-form"\n'
                    '[[robots]]\nname = "two"\nkind = "planar"\nlink_lengths = [1.0, 0.5]\n')
    with start_server("--workers", "1", config=path) as server:
        assert "robots=two" in server.log and "workers=1" in server.log
        with Client(connect=[server.endpoint], prefix="lab", timeout=5.0) as client:
            info = client.info("two")
            assert info.dof == 2
            request = model_request("two", [0.3, 0.4], [0.05, 0.0])
            request.method = pb.METHOD_UNSPECIFIED  # the server's default: the closed form
            robot = load_robot({"kind": "planar", "link_lengths": [1.0, 0.5]})
            problem = build_problem(robot, [0.3, 0.4], {}, {}, [0.05, 0.0])
            expected = Controller("closed-form").solve(problem).qdot
            assert np.allclose(client.solve(request).qdot, expected, atol=1e-9)
            with pytest.raises(ServiceError, match="unknown robot 'planar3'"):
                client.info("planar3")


def test_bad_config_exits_2(tmp_path):
    path = tmp_path / "serve.toml"
    path.write_text("workerz = 2\n")
    done = subprocess.run([sys.executable, "-m", "qpredund", "serve", "--config", str(path)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "workerz" in done.stderr


def test_busy_port_fails_to_start(service_server):
    done = subprocess.run([sys.executable, "-m", "qpredund", "serve", "--listen",
                           service_server.endpoint], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and "cannot start" in done.stderr


def test_command_line_client(service_server):
    base = [sys.executable, "-m", "qpredund", "client", "--connect", service_server.endpoint]
    request = json.dumps({"q": list(PAPER_THETA0), "eeVelocity": [0.1, 0.0], "seq": 12,
                          "terms": [{"point": "link1", "velocity": [-0.02, 0.0], "weight": 1}]})
    done = subprocess.run(base + ["--robot", "planar3", "--request", request],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    reply = json.loads(done.stdout)
    assert reply["status"] == "STATUS_OK" and reply["seq"] == "12" and len(reply["qdot"]) == 3
    done = subprocess.run(base + ["--robot", "planar3", "--request", "-"], input='{"q": [1]}',
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and "STATUS_INVALID_REQUEST" in done.stdout
    done = subprocess.run(base + ["--robot", "panda", "--info"], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0 and json.loads(done.stdout)["dof"] == 7


# -- shutdown --------------------------------------------------------------------------------------

@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_signals_stop_cleanly(signum):
    server = start_server("--workers", "2")
    try:
        with Client(connect=[server.endpoint], timeout=5.0) as client:
            assert client.solve(paper_example()).status == pb.STATUS_OK
            assert len(client.servers()) == 1
            code = server.stop(signum)
            assert code == 0, server.log
            assert f"stopped (signal {signal.Signals(signum).name})" in server.log
            assert "1 solved" in server.log
    finally:
        if server.process.poll() is None:
            server.stop(signal.SIGKILL)


def test_stop_during_load_exits_0():
    server = start_server()
    stop = threading.Event()

    def load() -> None:
        try:
            with Client(connect=[server.endpoint], timeout=2.0, retries=0) as client:
                while not stop.is_set():
                    try:
                        client.solve(paper_example(qdot_limit=0.05))
                    except Exception:  # noqa: BLE001 - the server is going away
                        return
        except Exception:  # noqa: BLE001
            return

    threads = [threading.Thread(target=load) for _ in range(3)]
    for thread in threads:
        thread.start()
    try:
        time.sleep(1.0)  # let the load run for a while
        assert server.stop(signal.SIGTERM) == 0, server.log
    finally:
        stop.set()
        for thread in threads:
            thread.join(timeout=30)
        if server.process.poll() is None:
            server.stop(signal.SIGKILL)


def test_problem_with_many_terms_round_trips(client):
    rng = np.random.default_rng(0)
    dof = 7
    terms = tuple(Term(rng.normal(size=(3, dof)), rng.normal(size=3) * 0.01, 1.0, f"p{i}")
                  for i in range(5))
    problem = Problem(terms, rng.normal(size=(3, dof)), [0.1, 0.0, 0.0],
                      qdot_min=[-1.0] * dof, qdot_max=[1.0] * dof)
    response = client.solve(problem)
    assert np.allclose(response.qdot, Controller().solve(problem).qdot, atol=1e-7)


def test_the_example_control_loop_runs(service_server):
    script = Path(__file__).resolve().parents[1] / "clients" / "python" / "control_loop.py"
    done = subprocess.run([sys.executable, str(script), "--connect", service_server.endpoint],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = [line.split() for line in done.stdout.splitlines()]
    rows = [line for line in lines if line and line[0] in ("closed-form", "qp")]
    assert len(rows) == 3
    assert all(row[-1] == "-" for row in rows), done.stdout  # no trouble: tracked, no contact
