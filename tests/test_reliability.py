"""Reliability of ``qpredund serve``: load, a killed server, replicas and a hung one, bad input.

Real server processes on free loopback ports (scouting off), every process stopped through its own
PID; every loop is bounded (the bounds are hang guards, never performance claims). Every QP reply
any test receives goes through :func:`reliability_helpers.assert_safe_qp` (finite, inside its
bounds, on the task ``J_n qd = s Xd_n`` and under its extra rows). The figures quoted in the README
("Operations") are printed by these tests (``pytest -s -m reliability``).

What test_service.py already covers is not repeated here: each bad-input kind and its message, seq
matching of concurrent threads, SIGTERM/SIGINT shutdown, one reply of two replicas.
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from qpredund import Controller, Problem
from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.client import Client, ServiceError
from qpredund.errors import InvalidProblem
from qpredund.examples import paper_example
from qpredund.robots import load_robot
from qpredund.service.config import Defaults, default_robots
from qpredund.service.handlers import PoolCache, RequestHandler, ServedRobot, model_step
from qpredund.wire import parse_request, problem_from_request, request_from_problem

from reliability_helpers import (LoadClient, assert_safe_qp, bounded_call, json_config,
                                 load_variants, probe_session, qp_violations, replies, rss_mib,
                                 server_id, server_zid, stopped_counts, wait_until)
from service_fixtures import start_server

pytestmark = pytest.mark.reliability

#: Load: client processes, requests per client (20,000 in all), RSS checkpoints every 5,000.
CLIENTS, PER_CLIENT, PHASES = 4, 5000, 4
#: "Flat": the server's RSS may grow by at most this much from request 5,000 to 20,000
#: (4 MiB / 15,000 requests: under 280 bytes a request, far below any per-request leak of a
#: message, a reply or a session).
RSS_GROWTH_LIMIT_MIB = 4.0
#: The short lease of the replica test, ms (Zenoh's default is 10,000).
SHORT_LEASE_MS = 2000
#: Hang guard for one client call, s: far beyond (1 + retries) * timeout.
CALL_LIMIT_S = 30.0


# -- load ------------------------------------------------------------------------------------------

@pytest.mark.timeout(600)
def test_load_four_client_processes_every_request_answered_once_memory_flat():
    """4 processes x 5,000 requests at once: exactly one reply each (consolidation off), matched by
    seq, the qdot of a local Controller; the server solved exactly 20,000; its RSS stays flat."""
    server = start_server()  # two workers (the number of cores)
    clients: list[LoadClient] = []
    try:
        clients = [LoadClient(server.endpoint, index) for index in range(CLIENTS)]
        for client in clients:
            client.wait_ready()
        rss, reports = [], []
        for _phase in range(PHASES):
            for client in clients:  # all four send at once
                client.start_phase(PER_CLIENT // PHASES)
            reports.append([client.phase_report() for client in clients])
            rss.append(rss_mib(server.pid))
    finally:
        for client in clients:
            client.stop()
        server.stop()
    for phase in reports:
        for index, report in enumerate(phase):
            assert report["failures"] == [] and report["unsafe"] == 0, (index, report)
            assert report["matched"] == report["requests"] == report["replies"], (index, report)
    total = sum(r["matched"] for phase in reports for r in phase)
    assert total == CLIENTS * PER_CLIENT == 20_000
    counts = stopped_counts(server)
    assert counts == {"solved": 20_000, "invalid": 0, "refused": 0, "internal_errors": 0}, counts
    statuses: dict[str, int] = {}
    for phase in reports:
        for report in phase:
            for name, count in report["by_status"].items():
                statuses[name] = statuses.get(name, 0) + count
    assert statuses.get("STATUS_SCALED", 0) > 0 and statuses.get("STATUS_OK", 0) > 0
    growth = rss[-1] - rss[0]
    print(f"\nload: {total} requests from {CLIENTS} processes, {statuses}; max |qdot - local| "
          f"{max(r['max_diff'] for phase in reports for r in phase):.1e}; server RSS after "
          f"5k/10k/15k/20k: {', '.join(f'{v:.2f}' for v in rss)} MiB (growth {growth:+.2f} MiB)")
    assert growth <= RSS_GROWTH_LIMIT_MIB, rss


def test_answers_do_not_depend_on_the_workers_history():
    """A request without client_id gets the answer of a fresh Controller, whatever its worker
    solved before (regression: OSQP's adapted rho used to survive clear_warm_start, so a thin
    scaled problem or a singular P gave another vertex, up to 2.6 rad/s away, after others)."""
    robots = {entry.name: ServedRobot.load(entry) for entry in default_robots()}
    handler = RequestHandler(robots, Defaults(), max_sessions=4)
    pools = PoolCache()
    variants = load_variants()
    for rounds in range(3):
        for k, variant in enumerate(variants):
            served = robots.get(variant.request.robot)
            response, ok = handler.solve(variant.request.SerializeToString(), served, pools)
            assert ok and response.status == variant.status, (rounds, k, response.message)
            assert np.allclose(response.qdot, variant.qdot, rtol=0, atol=1e-7), (rounds, k)
            assert_safe_qp(variant.problem, response)


# -- a killed server -------------------------------------------------------------------------------

def test_restart_after_sigkill_bounded_failures_then_recovery(tmp_path):
    """The only server dies (SIGKILL, once with a query in flight) and comes back on the same port:
    every call in between fails with ServiceTimeout/ServiceUnavailable and returns (the control
    loop commands zero velocity), then the same Clients recover by themselves: one with Zenoh's
    default reconnection back-off, one with a short one (connect/retry)."""
    problem = paper_example(qdot_limit=0.12)
    expected = Controller().solve(problem).qdot
    fast_retry = json_config(tmp_path / "retry.json5", {"connect": {"retry": {
        "period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2}}})
    server = start_server("--workers", "1")
    port = server.port
    outcomes: dict[str, list[tuple[float, str, float]]] = {"default": [], "short retry": []}
    replacement = None

    with Client(connect=[server.endpoint], timeout=0.5, retries=1) as default, \
            Client(connect=[server.endpoint], timeout=0.5, retries=1,
                   zenoh_config_file=fast_retry) as short:
        clients = {"default": default, "short retry": short}

        def step(name: str) -> str:
            """One control cycle of one client: a qdot, or zero velocity."""
            outcome, value, took = bounded_call(lambda: clients[name].solve(problem),
                                                CALL_LIMIT_S)
            outcomes[name].append((time.monotonic(), outcome, took))
            assert outcome in ("ok", "ServiceTimeout", "ServiceUnavailable"), (outcome, value)
            if outcome == "ok":
                assert_safe_qp(problem, value)
                assert np.allclose(value.qdot, expected, atol=1e-8)
            return outcome  # anything else: the controller commands qdot = 0 this cycle

        try:
            assert all(step(name) == "ok" for name in clients for _ in range(10))
            # a crash with a query in flight: the server hangs on it (SIGSTOP), then dies
            server.send(signal.SIGSTOP)
            inflight: list[str] = []
            thread = threading.Thread(target=lambda: inflight.append(step("default")))
            thread.start()
            time.sleep(0.2)
            killed_at = time.monotonic()
            server.stop(signal.SIGKILL)
            thread.join(CALL_LIMIT_S + 5)
            assert not thread.is_alive() and inflight and inflight[0] != "ok", inflight
            # down for a while: a 50 Hz control loop keeps getting bounded failures
            while time.monotonic() - killed_at < 1.5:
                assert all(step(name) != "ok" for name in clients)
                time.sleep(0.02)
            replacement = start_server("--workers", "1", port=port)
            ready_at = time.monotonic()
            recovered_at: dict[str, float] = {}

            def cycle() -> bool:
                for name in clients:
                    if name not in recovered_at and step(name) == "ok":
                        recovered_at[name] = outcomes[name][-1][0]
                return len(recovered_at) == len(clients)

            assert wait_until(cycle, timeout=60.0, step=0.02), "no recovery within 60 s"
            assert all(step(name) == "ok" for name in clients for _ in range(10))
        finally:
            if server.process.poll() is None:
                server.send(signal.SIGCONT)
                server.stop(signal.SIGKILL)
            if replacement is not None:
                replacement.stop()
    failures = [o for name in clients for o in outcomes[name] if o[1] != "ok"]
    assert len(failures) >= 2
    print(f"\nrestart: {len(failures)} failed calls "
          f"({', '.join(sorted({o[1] for o in failures}))}), each a zero-velocity cycle; longest "
          f"failed call {max(o[2] for o in failures):.2f} s (timeout 0.5 s, 1 retry); server "
          f"ready again {ready_at - killed_at:.2f} s after the kill; recovered after it: "
          + ", ".join(f"{name} {recovered_at[name] - ready_at:.2f} s" for name in clients))


# -- replicas --------------------------------------------------------------------------------------

def _lease_config(tmp_path):
    return json_config(tmp_path / "lease.json5", {
        "transport": {"link": {"tx": {"lease": SHORT_LEASE_MS, "keep_alive": 4}}}})


def _answerers(session, payload: bytes, zids: dict[str, str], count: int) -> list[str]:
    """Send ``count`` queries with consolidation off; each must get exactly one normal reply."""
    names = []
    for _ in range(count):
        got = replies(session, "qpredund/solve", payload)
        assert len(got) == 1 and got[0].ok is not None, [str(r.err) for r in got if r.err]
        response = pb.SolveResponse.FromString(got[0].ok.payload.to_bytes())
        assert_safe_qp(paper_example(qdot_limit=0.12), response)
        names.append(zids[str(got[0].replier_id.zid)])
    return names


def test_replicas_one_answer_each_failover_and_a_hung_one_within_the_lease(tmp_path):
    """Two independent servers on the same keys (not connected to each other; clients connect to
    both): one reply per query, from one of them; SIGKILL the one answering and the next queries
    are answered by the other (the client's one retry covers the switch); a stopped (SIGSTOP)
    server is dropped when its lease expires and the other answers again."""
    lease = _lease_config(tmp_path)
    # a client-mode client re-attaching to the next endpoint: 1 s per unreachable one (default 10 s)
    attach = json_config(tmp_path / "attach.json5",
                         {"transport": {"unicast": {"open_timeout": 1000}}})
    problem = paper_example(qdot_limit=0.12)
    payload = request_from_problem(problem, seq=5).SerializeToString()
    servers: list = []

    def serve():
        server = start_server("--workers", "1", "--zenoh-config", str(lease))
        servers.append(server)
        return server

    def until_answered(client, since: float) -> tuple[float, int]:
        """Call until a reply comes (bounded: ten leases); (seconds since ``since``, failures)."""
        failures = 0
        while True:
            outcome, value, _took = bounded_call(lambda: client.solve(problem), CALL_LIMIT_S)
            if outcome == "ok":
                assert_safe_qp(problem, value)
                return time.monotonic() - since, failures
            assert outcome in ("ServiceTimeout", "ServiceUnavailable"), (outcome, value)
            failures += 1  # the control loop commands zero velocity and tries again next cycle
            assert time.monotonic() - since < 10 * SHORT_LEASE_MS / 1000 + 15, "never answered"
            time.sleep(0.02)

    try:
        a, b = serve(), serve()
        zids = {server_zid(a): "a", server_zid(b): "b"}
        by_name = {"a": a, "b": b}
        with Client(connect=[a.endpoint, b.endpoint], mode="peer", timeout=1.0) as client, \
                probe_session([a.endpoint, b.endpoint], mode="client") as attached_probe:
            assert wait_until(lambda: len(client.servers()) == 2, 20.0)
            # raw queries on the client's own session: the server its solve() calls go to
            answered = _answerers(client._session, payload, zids, 30)
            attached_answers = _answerers(attached_probe, payload, zids, 10)
            assert len(set(attached_answers)) == 1  # a client-mode session talks to one server
            victim = by_name[answered[-1]]
            survivor = b if victim is a else a
            with Client(connect=[victim.endpoint, survivor.endpoint], timeout=0.5,
                        zenoh_config_file=attach) as attached:
                assert attached.servers() == [server_id(victim)]  # attached to the victim
                victim.stop(signal.SIGKILL)
                killed_at = time.monotonic()
                for _ in range(20):  # at once: no sleep, no wait for the routing to settle
                    assert_safe_qp(problem, client.solve(problem))
                assert set(_answerers(client._session, payload, zids, 10)) == {
                    zids[server_zid(survivor)]}
                switched, attached_failures = until_answered(attached, killed_at)
        print(f"\nreplicas: 30 + 10 queries, one reply each (peer client: {sorted(set(answered))},"
              f" client-mode: {attached_answers[0]}); after SIGKILL of {answered[-1]} the peer "
              f"client's next 20 calls were all answered by the other, a client-mode client "
              f"re-attached in {switched:.2f} s ({attached_failures} failed calls)")

        # A hung replica: only its lease tells the others it is gone.
        c = serve()
        zids = {server_zid(survivor): "survivor", server_zid(c): "c"}
        by_name = {"survivor": survivor, "c": c}
        with Client(connect=[survivor.endpoint, c.endpoint], mode="peer", timeout=0.5) as client:
            assert wait_until(lambda: len(client.servers()) == 2, 20.0)
            # the server this client's queries go to (each session routes on its own)
            hung = by_name[_answerers(client._session, payload, zids, 5)[-1]]
            other = c if hung is survivor else survivor
            try:
                with Client(connect=[hung.endpoint, other.endpoint], timeout=0.5,
                            zenoh_config_file=attach) as attached:
                    assert attached.servers() == [server_id(hung)]
                    hung.send(signal.SIGSTOP)
                    stopped_at = time.monotonic()
                    detected, failures = until_answered(client, stopped_at)
                    assert wait_until(lambda: server_zid(hung) not in {
                        str(z) for z in client._session.info.peers_zid()}, 10.0)
                    assert client.servers() == [server_id(other)]
                    assert _answerers(client._session, payload, zids, 5) == \
                        [zids[server_zid(other)]] * 5
                    reattached, attached_failures = until_answered(attached, stopped_at)
            finally:
                # what a watchdog does next; and closing a session that is still trying to
                # reach the hung peer would wait for its open_timeout
                hung.stop(signal.SIGKILL)
        print(f"hung replica (SIGSTOP), lease {SHORT_LEASE_MS} ms: the peer client was answered "
              f"by the other after {detected:.2f} s ({failures} timed-out calls of 2 x 0.5 s), a "
              f"client-mode client after {reattached:.2f} s ({attached_failures} failed calls; "
              f"lease + its 1 s open_timeout)")
    finally:
        for server in servers:
            if server.process.poll() is None:
                server.send(signal.SIGCONT)
                server.stop(signal.SIGKILL)


# -- bad input -------------------------------------------------------------------------------------

#: ``QPREDUND_FUZZ_EXAMPLES=5000`` runs a longer, randomised fuzzing session (default: a fixed,
#: derandomised set, so that ``make test`` is repeatable).
FUZZ_EXAMPLES = int(os.environ.get("QPREDUND_FUZZ_EXAMPLES", "0")) or None
FUZZ = settings(max_examples=FUZZ_EXAMPLES or 300, derandomize=FUZZ_EXAMPLES is None,
                deadline=None, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])
#: Extreme inputs overflow inside the core (P = J'J of 1e200 entries is inf): numpy warns, the
#: controller answers solver_failed; the warnings are expected here.
OVERFLOW_WARNINGS = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning",
                                               "ignore:invalid value encountered:RuntimeWarning")
SOLVER_STATUSES = (pb.STATUS_OK, pb.STATUS_SCALED, pb.STATUS_INFEASIBLE, pb.STATUS_SINGULAR,
                   pb.STATUS_SOLVER_FAILED)

EXTREMES = [0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e-9, 1e6, -1e6, 1e154, 1e300, -1e300,
            math.inf, -math.inf, math.nan]
FLOATS = st.one_of(st.floats(-2.0, 2.0), st.sampled_from(EXTREMES),
                   st.floats(allow_nan=True, allow_infinity=True))
SMALL = st.floats(-1.5, 1.5)
ROBOTS = {"planar3": load_robot({"kind": "planar", "link_lengths": [1.0, 1.0, 1.0]}),
          "panda": load_robot({"kind": "panda"})}


@st.composite
def _matrix(draw, rows: int, cols: int) -> pb.Matrix:
    return pb.Matrix(rows=rows, cols=cols,
                     data=draw(st.lists(SMALL, min_size=rows * cols, max_size=rows * cols)))


@st.composite
def _valid_request(draw) -> tuple[str, pb.SolveRequest]:
    """A well-formed request (raw mode or a served robot), with plausible values."""
    mode = draw(st.sampled_from(["raw", "raw", "planar3", "panda"]))
    request = pb.SolveRequest(seq=draw(st.integers(0, 2**64 - 1)))
    if mode == "raw":
        dof, task = draw(st.integers(1, 6)), draw(st.integers(1, 3))
        request.ee_jacobian.CopyFrom(draw(_matrix(task, dof)))
        for _ in range(draw(st.integers(0, 3))):
            rows = draw(st.integers(1, 3))
            term = request.terms.add(weight=draw(st.floats(0.0, 3.0)))
            term.jacobian.CopyFrom(draw(_matrix(rows, dof)))
            term.velocity[:] = draw(st.lists(SMALL, min_size=rows, max_size=rows))
    else:
        robot = ROBOTS[mode]
        dof, task = robot.dof, robot.ee_task_size
        request.robot = draw(st.sampled_from([mode, ""]))
        request.q[:] = draw(st.lists(st.floats(-3.0, 3.0), min_size=dof, max_size=dof))
        points = [p for p in robot.control_points if p != robot.ee_point]
        for point in draw(st.lists(st.sampled_from(points), max_size=3, unique=True)):
            request.terms.add(point=point, weight=draw(st.floats(0.0, 3.0)),
                              velocity=draw(st.lists(SMALL, min_size=robot.workspace_dim,
                                                     max_size=robot.workspace_dim)))
        if draw(st.booleans()):
            constraints = request.constraints
            constraints.position_limits = draw(st.booleans())
            if draw(st.booleans()):
                constraints.qddot_max[:] = [draw(st.floats(0.1, 50.0))]
            if mode == "panda" and draw(st.booleans()):
                constraints.collision = True
                request.obstacles.add(id="ball", sphere=pb.Sphere(
                    center=draw(st.lists(SMALL, min_size=3, max_size=3)),
                    radius=draw(st.floats(0.01, 0.3))))
    request.ee_velocity[:] = draw(st.lists(st.floats(-0.5, 0.5), min_size=task, max_size=task))
    bounds = draw(st.sampled_from(["none", "both", "both", "lower", "upper"]))
    limit = draw(st.lists(st.floats(0.0, 3.0), min_size=dof, max_size=dof))
    if bounds in ("both", "lower"):
        request.qdot_min[:] = [-v for v in limit]
    if bounds in ("both", "upper"):
        request.qdot_max[:] = limit
    if draw(st.integers(0, 4)) == 0:
        rows = draw(st.integers(1, 3))
        request.inequality_matrix.CopyFrom(draw(_matrix(rows, dof)))
        request.inequality_bound[:] = draw(st.lists(st.floats(0.0, 1.0), min_size=rows,
                                                    max_size=rows))
    request.method = draw(st.sampled_from([0, 1, 1, 1, 2, 3, 4, 5]))
    request.solver = draw(st.sampled_from([0, 1, 2]))
    request.strict, request.cross_check = draw(st.booleans()), draw(st.booleans())
    request.ee_weight = draw(st.sampled_from([0.0, 1.0, 1e-3, 10.0]))
    request.client_id = draw(st.sampled_from(["", "", "fuzz-a", "fuzz-b"]))
    return mode, request


def _float_fields(request: pb.SolveRequest) -> list:
    """Every repeated double field of the message (and its nested ones) that has values."""
    fields = [request.q, request.ee_velocity, request.qdot_min, request.qdot_max,
              request.ee_jacobian.data, request.inequality_matrix.data, request.inequality_bound]
    for term in request.terms:
        fields += [term.velocity, term.jacobian.data]
    for obstacle in request.obstacles:
        fields += [obstacle.sphere.center]
    return [f for f in fields if len(f)]


@st.composite
def wrong_requests(draw) -> tuple[str, bytes]:
    """Structurally valid messages, mostly wrong: a valid request with 0-3 mutations."""
    mode, request = draw(_valid_request())
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from([
            "extreme", "extreme", "extreme", "grow", "shrink", "shape", "swap_bounds", "enum",
            "robot", "client_id", "clear_ee", "negative_weight", "labels", "raw_model_fields",
            "many_terms", "obstacle"]))
        fields = _float_fields(request)
        if kind == "extreme" and fields:
            field = draw(st.sampled_from(fields))
            field[draw(st.integers(0, len(field) - 1))] = draw(FLOATS)
        elif kind == "grow" and fields:
            draw(st.sampled_from(fields)).append(draw(FLOATS))
        elif kind == "shrink" and fields:
            field = draw(st.sampled_from(fields))
            del field[draw(st.integers(0, len(field) - 1))]
        elif kind == "shape":
            matrix = draw(st.sampled_from([request.ee_jacobian, request.inequality_matrix]
                                          + [t.jacobian for t in request.terms]))
            matrix.rows = draw(st.sampled_from([0, 1, 2, 7, 65, 513, 2**32 - 1]))
            matrix.cols = draw(st.sampled_from([0, 1, 3, 7, 600, 2**32 - 1]))
        elif kind == "swap_bounds" and request.qdot_min and request.qdot_max:
            lower, upper = list(request.qdot_min), list(request.qdot_max)
            request.qdot_min[:], request.qdot_max[:] = upper, lower
        elif kind == "enum":
            request.method = draw(st.sampled_from([6, 99, 2**31 - 1, -1]))
            request.solver = draw(st.sampled_from([0, 3, -7]))
        elif kind == "robot":
            request.robot = draw(st.sampled_from(["panda", "planar3", "nosuch", "*", "a/b"]))
        elif kind == "client_id":
            request.client_id = draw(st.sampled_from(["x" * 257, "\u00e9\u4e2d", "fuzz-a"]))
        elif kind == "clear_ee":
            request.ClearField("ee_jacobian")
        elif kind == "negative_weight" and request.terms:
            request.terms[0].weight = draw(st.sampled_from([-1.0, -0.0, math.nan, math.inf]))
        elif kind == "labels":
            request.inequality_labels[:] = draw(st.lists(st.text(max_size=5), max_size=3))
        elif kind == "raw_model_fields":
            if mode == "raw":
                request.q[:] = [0.0, 0.0, 0.0]
            else:
                request.ee_jacobian.CopyFrom(pb.Matrix(rows=1, cols=1, data=[1.0]))
        elif kind == "many_terms":
            template = request.terms[0] if request.terms else pb.Term(point="link1")
            for _ in range(draw(st.sampled_from([5, 257]))):
                request.terms.add().CopyFrom(template)
        elif kind == "obstacle":
            obstacle = request.obstacles.add(id=draw(st.sampled_from(["o", "ball"])))
            if draw(st.booleans()):
                obstacle.capsule.a[:] = draw(st.lists(FLOATS, max_size=4))
                obstacle.capsule.b[:] = draw(st.lists(FLOATS, max_size=4))
                obstacle.capsule.radius = draw(FLOATS)
            obstacle.flexible = draw(st.booleans())
            obstacle.max_impact_speed = draw(FLOATS)
    return mode, request.SerializeToString()


@st.composite
def mutated_bytes(draw) -> tuple[str, bytes]:
    """The bytes of a valid request with bytes flipped, inserted, deleted or cut off."""
    mode, request = draw(_valid_request())
    data = bytearray(request.SerializeToString())
    for _ in range(draw(st.integers(1, 4))):
        if not data:
            break
        at = draw(st.integers(0, len(data) - 1))
        action = draw(st.sampled_from(["flip", "insert", "delete", "truncate"]))
        if action == "flip":
            data[at] ^= 1 << draw(st.integers(0, 7))
        elif action == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=8))
        elif action == "delete":
            del data[at:at + draw(st.integers(1, 8))]
        else:
            del data[at:]
    return mode, bytes(data)


def _solve_checked(solver, payload: bytes, served, pools):
    """The handler's ``(response, ok)``, its reply checked."""
    response, ok = solver.solve(payload, served, pools)
    check_reply(response, ok, payload, served)
    return response, ok


@pytest.fixture(scope="module")
def handler():
    robots = {entry.name: ServedRobot.load(entry) for entry in default_robots()}
    return RequestHandler(robots, Defaults(), max_sessions=8), robots, PoolCache()


def _problem_as_served(request: pb.SolveRequest, served):
    if served is None:
        return problem_from_request(request)
    return Problem.from_step(model_step(request, served))


def check_reply(response: pb.SolveResponse, ok: bool, payload: bytes, served) -> None:
    """The properties of every reply to any payload (see the module docstring)."""
    assert isinstance(response, pb.SolveResponse)
    try:
        request = parse_request(payload)
    except InvalidProblem:
        request = None
    if request is not None:
        assert response.seq == request.seq  # echoed on error replies too
    if not ok:
        assert response.status == pb.STATUS_INVALID_REQUEST and response.message.strip(), response
        assert len(response.qdot) == 0
        return
    assert response.status in SOLVER_STATUSES, response
    qdot = np.asarray(response.qdot)
    assert np.isfinite(qdot).all(), response
    assert request is not None
    if request.method in (pb.METHOD_UNSPECIFIED, pb.METHOD_QP):
        problem = _problem_as_served(request, served)
        violations = qp_violations(problem, response)
        assert not violations, (violations, request)


def _served(robots, mode: str):
    return None if mode == "raw" else robots[mode]


@pytest.mark.timeout(300)
@OVERFLOW_WARNINGS
@FUZZ
@given(payload=st.binary(max_size=2048), mode=st.sampled_from(["raw", "planar3", "panda"]))
def test_fuzz_raw_bytes(handler, payload, mode):
    solver, robots, pools = handler
    _solve_checked(solver, payload, _served(robots, mode), pools)


@pytest.mark.timeout(300)
@OVERFLOW_WARNINGS
@FUZZ
@given(case=mutated_bytes())
def test_fuzz_mutated_request_bytes(handler, case):
    solver, robots, pools = handler
    mode, payload = case
    _solve_checked(solver, payload, _served(robots, mode), pools)


@pytest.mark.timeout(300)
@OVERFLOW_WARNINGS
@FUZZ
@given(case=wrong_requests())
def test_fuzz_structurally_valid_wrong_messages(handler, case):
    solver, robots, pools = handler
    mode, payload = case
    _solve_checked(solver, payload, _served(robots, mode), pools)


@pytest.mark.timeout(300)
@OVERFLOW_WARNINGS
def test_fuzz_burst_against_a_live_server(handler):
    """The same wrong messages, sent to a real server: each gets one reply (normal or
    STATUS_INVALID_REQUEST with a message) that agrees with the handler in-process; the server
    neither crashes nor logs an internal error, and answers a good request afterwards."""
    _shared, robots, _pools = handler
    # a handler of its own: its client_id sessions see exactly what the server's see
    local, pools = RequestHandler(robots, Defaults(), max_sessions=8), PoolCache()
    server = start_server("--workers", "2")
    seen = {"ok": 0, "invalid": 0}
    try:
        with Client(connect=[server.endpoint], timeout=20.0, retries=0) as client:
            @settings(FUZZ, max_examples=150 if FUZZ_EXAMPLES is None else FUZZ_EXAMPLES)
            @given(case=wrong_requests())
            def burst(case):
                mode, payload = case
                key = "qpredund/solve" if mode == "raw" else f"qpredund/robots/{mode}/solve"
                served = _served(robots, mode)
                expected, expected_ok = _solve_checked(local, payload, served, pools)
                try:
                    response, ok = client.solve_bytes(key, payload), True
                except ServiceError as error:
                    response, ok = error.response, False
                check_reply(response, ok, payload, served)
                assert ok == expected_ok, (response, expected)
                assert response.status == expected.status, (response, expected)
                seen["ok" if ok else "invalid"] += 1

            burst()
            assert server.process.poll() is None, server.log[-3000:]
            good = client.solve(paper_example(qdot_limit=0.12))
            assert good.status == pb.STATUS_OK
            assert_safe_qp(paper_example(qdot_limit=0.12), good)
    finally:
        server.stop()
    counts = stopped_counts(server)
    assert counts["internal_errors"] == 0, server.log[-3000:]
    assert "internal error on" not in server.log, server.log[-3000:]
    assert seen["ok"] > 0 and seen["invalid"] > 0, seen
    print(f"\nlive fuzz burst: {seen['ok']} normal replies, {seen['invalid']} invalid-request "
          f"replies, server counters {counts}")


@OVERFLOW_WARNINGS
def test_data_beyond_osqp_infinity_on_a_fresh_workspace_is_answered():
    """ee_velocity 1e31 (> OSQP_INFTY): the first request of its size must get a reply, not an
    exception out of the handler (regression: osqp.OSQPException escaped, "internal error")."""
    robots = {entry.name: ServedRobot.load(entry) for entry in default_robots()}
    handler = RequestHandler(robots, Defaults(), max_sessions=4)
    request = request_from_problem(paper_example(qdot_limit=0.5), seq=2)
    request.ee_velocity[0] = 1e31  # past Problem's own validation: straight onto the wire
    payload = request.SerializeToString()
    response, ok = handler.solve(payload, None, PoolCache())
    check_reply(response, ok, payload, None)


@OVERFLOW_WARNINGS
def test_data_beyond_osqp_infinity_never_gets_the_previous_answer():
    """ee_velocity 1e200 after a normal request of the same size on the same worker (regression:
    the previous request's qdot came back as STATUS_OK - OSQP kept the old data and the task
    check overflowed - another client's command)."""
    robots = {entry.name: ServedRobot.load(entry) for entry in default_robots()}
    handler, pools = RequestHandler(robots, Defaults(), max_sessions=4), PoolCache()
    normal = request_from_problem(paper_example(qdot_limit=0.5), seq=1).SerializeToString()
    assert handler.solve(normal, None, pools)[0].status == pb.STATUS_OK
    request = request_from_problem(paper_example(qdot_limit=0.5), seq=2)
    request.ee_velocity[0] = 1e200
    payload = request.SerializeToString()
    response, ok = handler.solve(payload, None, pools)
    check_reply(response, ok, payload, None)


#: Found by the randomised fuzz (QPREDUND_FUZZ_EXAMPLES): planar3 stretched out (q ~ 0, a singular
#: task), two joints all but locked, an all-zero extra row and acceleration rows.
SLOW_PROXQP_REQUEST = (
    'robot: "planar3" q: -4.719350659579098e-14 q: 0.0 q: -9.743104149267105e-71 '
    'ee_velocity: -1.181845673343678e-93 ee_velocity: 0.3258383268515346 '
    'qdot_min: -1e-08 qdot_min: -1.0410940361406214e-10 qdot_min: -1.8184645501763654 '
    'qdot_max: 1e-08 qdot_max: 1.0410940361406214e-10 qdot_max: 1.8184645501763654 '
    'method: METHOD_QP solver: SOLVER_PROXSUITE constraints { qddot_max: 49.570781677458406 } '
    'inequality_matrix { rows: 1 cols: 3 data: 0 data: 0 data: 0 } inequality_bound: 0')


def test_slow_proxqp_request_gives_up_in_bounded_time():
    from google.protobuf import text_format

    from qpredund.solvers.base import SolverSettings

    request = text_format.Parse(SLOW_PROXQP_REQUEST, pb.SolveRequest())
    planar = ServedRobot.load(default_robots()[0])
    result = Controller("qp", "proxsuite").solve(model_step(request, planar))
    # Regression: max_iter bounded ProxQP's outer loop only and this ran 23.5 million inner
    # iterations (~2 minutes); max_iter_in now bounds each outer step.
    # ProxQP's iteration count is of inner iterations. It still fails this problem (OSQP solves
    # it): a valid outcome, now reached in bounded time.
    settings = SolverSettings()
    assert result.iterations <= settings.proxsuite_max_iter * settings.proxsuite_max_iter_in, result
