"""Stopping, crashing and replacing a replica while a client keeps querying (issue 12).

A 100 Hz control loop (:class:`qpredund.bench.restarts.Prober`) queries replicated ``qpredund
serve`` processes (free loopback ports, scouting off, stopped by PID) while *the replica that
answered last* (``SolveResponse.server_id``) is stopped: so each round hits the replica the client's
routes lead to, and a round cannot pass because the other replica happened to be answering.

What is asserted, per topology (README "Operations"):

* peer-mode clients connected to every replica, and clients behind a Zenoh router: a graceful stop
  (SIGTERM) and the README's rolling restart leave **no query unanswered**, even without the
  client's retry; a crash (SIGKILL) loses at most the query in flight (the client's retry gets
  the next one through); a replica restarted on its endpoint takes over the service;
* client-mode clients connected straight to the replicas: after any of these the client is
  answered again (it re-attaches to the next endpoint; the queries meanwhile fail fast with
  ServiceUnavailable, or get the "server stopping" error reply: counted, never a hang);
* the Rust client, peer mode: answered by the other replica after the one answering it stops.

The root cause is checked on its own, with bare Zenoh sessions in this process: with
eclipse-zenoh 1.10.2 a peer keeps routing a key to a complete queryable that was undeclared while
another complete one remains; the server's hand-over (qpredund/service/server.py) avoids it.
``pytest -s`` prints the figures.
"""

from __future__ import annotations

import json
import re
import signal
import socket
import subprocess
import threading
import time

import pytest

from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.bench.restarts import Deployment, run_event, wait_visible
from qpredund.examples import paper_example
from qpredund.service.process import start_server
from qpredund.wire import request_from_problem

from reliability_helpers import probe_session, replies, server_id
from test_rust_client import CARGO, binary  # noqa: F401 - the build step's binary (make rust)

pytestmark = [pytest.mark.reliability, pytest.mark.timeout(300)]

#: Rounds of a graceful stop of the answering replica in the peer topology (each would lose the
#: service for every later query with the old undeclare-then-close shutdown).
GRACEFUL_ROUNDS = 5
#: How long the loop keeps going after each event, s.
AFTER_S = 1.0
PROBLEM = paper_example(qdot_limit=0.12)
#: What the Rust client prints when a reply comes from another replica than the previous one.
ANSWERED_BY = re.compile(r"answered by (\S+) from step (\d+)")


def _print(label: str, result: dict) -> None:
    print(f"\n{label}: gap {result['longest_gap_ms']:.0f} ms, {result['unanswered']} unanswered "
          f"{result['errors'] or ''} of {result['queries']}, stop took {result['stop_s']:.2f} s, "
          f"answered by {result['by']} (stopped {result['victim']})", end="")


def _round(deployment: Deployment, client, event: str, watcher=None) -> dict:
    for name in list(deployment.replicas):
        wait_visible(watcher or client, name)
    result = run_event(deployment, client, event, after=AFTER_S, watcher=watcher)
    assert result["exit_code"] == (-signal.SIGKILL if event == "crash" else 0), result
    _print(f"{deployment.topology} {event}", result)
    return result


def _answered_at_the_end(result: dict, deployment: Deployment) -> None:
    """The service is back: the loop's last answers came from a replica that is still up."""
    assert result["by"] and result["by"][-1] in deployment.replicas, result


# -- the root cause, with bare Zenoh sessions --------------------------------------------------

def _port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _session(mode: str, listen=(), connect=()):
    import zenoh

    from qpredund.service.config import zenoh_config

    config = zenoh_config(mode=mode, listen=list(listen), connect=list(connect))
    config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    return zenoh.open(config)


def _who(session, key: str) -> list[bytes]:
    return [r.ok.payload.to_bytes() for r in session.get(key, timeout=0.5) if r.ok is not None]


@pytest.mark.parametrize("stop", ["undeclare, close", "hand over, close"])
def test_zenoh_peer_routes_after_one_of_two_complete_queryables_goes(stop):
    """Two peers with a complete queryable each on their own port; a peer connected to both.
    The one it queries undeclares its queryable and closes: with Zenoh 1.10.2 every later query
    goes unanswered (the peer's route still leads to the closed one); the server's hand-over (an
    incomplete twin declared first, the complete one undeclared, a second twin declared) moves the
    route to the other one before the close."""
    key = "restart-test/solve"
    ends = [f"tcp/127.0.0.1:{_port()}" for _ in range(2)]
    a, b = _session("peer", [ends[0]]), _session("peer", [ends[1]])
    sessions = {b"a": a, b"b": b}
    queryables = {name: s.declare_queryable(key, lambda q, n=name: q.reply(key, n), complete=True)
                  for name, s in sessions.items()}
    client = _session("peer", connect=ends)
    try:
        deadline = time.monotonic() + 10
        while not (answer := _who(client, key)) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert answer, "no answer before the stop"
        name = answer[0]
        victim, other = sessions[name], b"b" if name == b"a" else b"a"
        if stop == "undeclare, close":
            queryables[name].undeclare()
        else:
            # the twins stay referenced (declared) until the close, as in the server
            twins = [victim.declare_queryable(key, lambda q: q.reply(key, b"twin"), complete=False)]
            queryables[name].undeclare()
            twins.append(victim.declare_queryable(key, lambda q: q.drop(), complete=False))
            time.sleep(0.2)
            assert _who(client, key) == [other]  # rerouted before the close
        victim.close()
        after = [_who(client, key) for _ in range(4)]
    finally:
        for s in (client, a, b):
            if not s.is_closed():
                s.close()
    if stop == "undeclare, close":
        # If this fails, Zenoh reroutes by itself now (eclipse-zenoh/zenoh#2660 extended to peers):
        # the hand-over in qpredund/service/server.py is still correct, just no longer needed.
        assert after == [[]] * 4, f"the peer rerouted after an undeclaration: {after}"
    else:
        assert after == [[other]] * 4, after


# -- the server id -------------------------------------------------------------------------------

def test_every_reply_names_its_server():
    """``SolveResponse.server_id``: ``--server-id`` or ``<hostname>-<pid>``, in normal and error
    replies; the liveliness token has the same name."""
    from qpredund.client import Client, ServiceError

    named = start_server("--workers", "1", "--server-id", "arm-controller-7")
    unnamed = start_server("--workers", "1")
    try:
        with Client(connect=[named.endpoint], timeout=5.0) as client:
            assert client.solve(PROBLEM).server_id == "arm-controller-7"
            with pytest.raises(ServiceError) as error:
                client.solve_bytes("qpredund/solve", b"\xff\xff")
            assert error.value.response.server_id == "arm-controller-7"
            assert client.servers() == ["arm-controller-7"]
        with Client(connect=[unnamed.endpoint], timeout=5.0) as client:
            default = client.solve(PROBLEM).server_id
            assert default == server_id(unnamed)
            assert re.fullmatch(rf"[A-Za-z0-9_.\-]+-{unnamed.pid}", default), default
    finally:
        named.stop()
        unnamed.stop()


# -- a query in flight --------------------------------------------------------------------------

def test_a_query_in_flight_during_a_graceful_stop_is_answered():
    """The only replica is frozen (SIGSTOP), a query and SIGTERM reach it, it resumes: the query
    gets its answer (one reply, from that replica, no retry) and the server exits 0."""
    server = start_server("--workers", "1", "--server-id", "frozen")
    payload = request_from_problem(PROBLEM, seq=77).SerializeToString()
    try:
        with probe_session([server.endpoint], mode="peer") as session:
            assert len(replies(session, "qpredund/solve", payload, timeout=5.0)) == 1
            got: list = []
            server.send(signal.SIGSTOP)
            asking = threading.Thread(target=lambda: got.extend(
                replies(session, "qpredund/solve", payload, timeout=10.0)))
            asking.start()
            time.sleep(0.3)  # the query waits in the frozen server's socket
            server.send(signal.SIGTERM)
            server.send(signal.SIGCONT)
            asking.join(15.0)
            assert not asking.is_alive()
        assert server.stop() == 0, server.log
    finally:
        if server.process.poll() is None:
            server.send(signal.SIGCONT)
            server.stop(signal.SIGKILL)
    assert len(got) == 1 and got[0].ok is not None, [str(r.err) for r in got if r.err]
    response = pb.SolveResponse.FromString(got[0].ok.payload.to_bytes())
    assert (response.seq, response.server_id, response.status) == (77, "frozen", pb.STATUS_OK)


# -- topologies ------------------------------------------------------------------------------------

def test_peer_clients_graceful_stops_lose_no_query(tmp_path):
    """Peer-mode client connected to every replica, no retry: GRACEFUL_ROUNDS graceful stops of
    the answering replica, each followed by a fresh replica: not one query unanswered."""
    with Deployment("peer") as deployment:
        deployment.start()
        deployment.start()
        with deployment.client(tmp_path / "client.json5", retries=0) as client:
            for _ in range(GRACEFUL_ROUNDS):
                result = _round(deployment, client, "graceful")
                assert result["unanswered"] == 0, result
                _answered_at_the_end(result, deployment)
                assert result["by"][-1] != result["victim"]
                deployment.start()


@pytest.mark.parametrize("topology", ["peer", "router"])
def test_crash_restart_and_rolling_restart(topology, tmp_path):
    """Peer clients, and client-mode clients behind a router (peer-mode replicas connected to it):

    * crash (SIGKILL) of the answering replica: at most the query in flight is lost (no retry
      here would save it) and, rarely, the one after it; the rest are answered by the other;
    * restart: the crashed replica's successor comes up on a free slot, becomes visible, and
      takes over when the other one stops gracefully: no query unanswered;
    * the README's rolling restart, twice: no query unanswered.
    """
    with Deployment(topology) as deployment:
        deployment.start()
        deployment.start()
        with deployment.client(tmp_path / "client.json5", retries=0) as client:
            crash = _round(deployment, client, "crash")
            # the query in flight times out; in 2 of 7 full-suite runs of 2026-12-15 (peer mode,
            # both times a 0.52 s gap) the next query also went unanswered at once
            # (ServiceUnavailable: still routed to the killed replica). Never more than that.
            assert crash["unanswered"] <= 2, crash
            assert crash["longest_gap_ms"] < 1500.0, crash
            _answered_at_the_end(crash, deployment)
            successor = deployment.start()
            graceful = _round(deployment, client, "graceful")  # stops the one that stayed
            assert graceful["unanswered"] == 0 and graceful["by"][-1] == successor, graceful
            for _ in range(2):
                rolling = _round(deployment, client, "rolling")
                assert rolling["unanswered"] == 0, rolling
                assert rolling["by"][-1] == rolling["new"], rolling


def test_client_mode_clients_reattach(tmp_path):
    """Client-mode clients connected straight to the replicas attach to one: when it stops,
    crashes or is replaced, the client moves to the next endpoint. The queries in between fail
    fast (ServiceUnavailable, or the "server stopping" error reply; the client's one retry; after
    a crash the query in flight times out), the loop keeps its period, and the service comes
    back."""
    with Deployment("client") as deployment:
        deployment.start()
        deployment.start()
        with deployment.client(tmp_path / "client.json5") as client, \
                deployment.watcher(tmp_path / "watcher.json5") as watcher:
            for event in ("graceful", "crash", "rolling"):
                result = _round(deployment, client, event, watcher=watcher)
                allowed = {"ServiceUnavailable", "ServiceError"}
                if event == "crash":  # the query in flight to the dead replica: its timeout
                    allowed.add("ServiceTimeout")
                assert set(result["errors"]) <= allowed, result
                _answered_at_the_end(result, deployment)
                if event != "rolling":
                    deployment.start()


# -- the Rust client ------------------------------------------------------------------------------

@pytest.mark.rust
@pytest.mark.skipif(CARGO is None, reason="cargo not found: the Rust client is not built")
def test_rust_client_peer_mode_graceful_stop(binary):
    """The Rust client's control loop (50 Hz, peer mode, connected to both replicas) prints which
    replica answers; the one answering it stops gracefully: the other answers the rest of the
    loop, with at most a few late steps (zero velocity commanded), never an outage."""
    steps, rate = 250, 50.0
    with Deployment("peer") as deployment:
        names = [deployment.start(), deployment.start()]
        process = subprocess.Popen(
            [str(binary), "--robot", "planar3", "--rate", str(rate), "--requests", str(steps),
             "--mode", "peer", *sum((["--connect", e] for e in deployment.client_endpoints()), [])],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines: list[str] = []
        victim = None
        try:
            for line in process.stdout:  # ends when the loop does (250 steps at 50 Hz: 5 s)
                lines.append(line)
                match = ANSWERED_BY.search(line)
                if match and victim is None:  # the replica answering it: stop that one
                    victim = match.group(1)
                    assert deployment.stop(victim) == 0
            process.wait(timeout=60)
        finally:
            if process.poll() is None:
                process.kill()
                process.wait(timeout=10)
    output = "".join(lines)
    print("\n" + output)
    assert victim in names, output
    switches = ANSWERED_BY.findall(output)
    assert switches[-1][0] == next(n for n in names if n != victim), output
    late = int(re.search(r"(\d+) late", output).group(1))
    assert late <= steps // 10, output
