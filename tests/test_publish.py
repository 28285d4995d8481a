"""``qpredund serve --publish-state`` (StepState per solved step, rate-limited, off the request
path) and the viewer's live mode (``qpredund view --connect``) attached to such a server."""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import numpy as np
import pytest

from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.client import Client, model_request
from qpredund.errors import QpredundError
from qpredund.scenario import load_scenario
from qpredund.service.publish import PublishOptions, StatePublisher, state_key, step_state
from service_fixtures import free_port, start_server

REQUESTS = 200
RATE_HZ = 20.0


def paper_requests(count: int) -> list[pb.SolveRequest]:
    """``count`` model-mode requests for planar3 along a sweep of postures, explicit references."""
    requests = []
    for k in range(count):
        q = np.radians([180.0 - 0.1 * k, -90.0 + 0.05 * k, 0.0])
        requests.append(model_request("planar3", q, [0.05, 0.0],
                                      references={"link1": [-0.1, 0.1], "link2": [-0.1, 0.1]},
                                      qdot_min=[-1.0] * 3, qdot_max=[1.0] * 3, seq=k + 1))
    return requests


def answers(endpoint: str, requests: list[pb.SolveRequest]) -> list[tuple]:
    with Client(connect=[endpoint], timeout=10.0) as client:
        replies = [client.solve(request) for request in requests]
    return [(r.status, tuple(np.round(r.qdot, 12))) for r in replies]


def test_publishing_server_gives_the_same_answers_and_publishes_the_latest_states():
    import zenoh

    from qpredund.service.config import zenoh_config

    requests = paper_requests(REQUESTS)
    plain = start_server("--workers", "1")
    try:
        expected = answers(plain.endpoint, requests)
    finally:
        assert plain.stop() == 0
    publishing = start_server("--workers", "1", "--publish-state", "--publish-rate", str(RATE_HZ))
    received: list[pb.StepState] = []
    lock = threading.Lock()

    def on_sample(sample) -> None:
        with lock:
            received.append(pb.StepState.FromString(sample.payload.to_bytes()))

    config = zenoh_config(mode="client", connect=[publishing.endpoint])
    config.insert_json5("listen/endpoints", "[]")
    session = zenoh.open(config)
    try:
        subscriber = session.declare_subscriber(state_key("planar3", "qpredund"), on_sample)
        time.sleep(0.5)  # the subscription reaches the server before the first state
        started = time.monotonic()
        got = answers(publishing.endpoint, requests)
        elapsed = time.monotonic() - started
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:       # the last state comes within one period
            with lock:
                if received and received[-1].seq == requests[-1].seq:
                    break
            time.sleep(0.05)
        subscriber.undeclare()
    finally:
        session.close()
        assert publishing.stop() == 0
    assert got == expected                     # every request answered, the same answers
    with lock:
        states = list(received)
    assert states, "no StepState published"
    # Rate-limited: at most one per period (plus the first and the last); the rest skipped.
    assert len(states) <= (elapsed + 1.0) * RATE_HZ + 2
    assert len(states) + sum(s.skipped for s in states) == REQUESTS  # none lost
    last = states[-1]
    assert last.seq == requests[-1].seq and last.robot == "planar3"
    np.testing.assert_allclose(last.q, requests[-1].q)
    assert (last.status, tuple(np.round(last.qdot, 12))) == expected[-1]
    assert [t.point for t in last.references] == ["link1", "link2"]


def test_offer_keeps_only_the_latest_state_and_flush_reports_the_skipped_ones():
    import zenoh

    from qpredund.service.config import zenoh_config

    config = zenoh_config(mode="peer")
    config.insert_json5("listen/endpoints", "[]")
    session = zenoh.open(config)
    received: list[pb.StepState] = []
    try:
        subscriber = session.declare_subscriber(
            "qpredund/state/**",
            lambda sample: received.append(pb.StepState.FromString(sample.payload.to_bytes())))
        publisher = StatePublisher(session, "qpredund", PublishOptions())
        requests = paper_requests(5)
        for request in requests:                 # the thread is not started: nothing publishes
            publisher.offer("planar3", request.SerializeToString(),
                            pb.SolveResponse(status=pb.STATUS_OK))
        publisher.offer("", requests[0].SerializeToString(), pb.SolveResponse())
        assert publisher.flush() == 2 and publisher.flush() == 0
        deadline = time.monotonic() + 5
        while len(received) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)
        by_robot = {state.robot: state for state in received}
        assert by_robot["planar3"].seq == requests[-1].seq and by_robot["planar3"].skipped == 4
        assert by_robot[""].skipped == 0          # raw mode, on qpredund/state/raw
        subscriber.undeclare()
    finally:
        session.close()
    assert state_key("", "qpredund") == "qpredund/state/raw"


def test_step_state_copies_the_request_and_the_reply():
    request = paper_requests(1)[0]
    request.client_id, request.seq = "arm-1", 7
    response = pb.SolveResponse(qdot=[0.1, 0.2, 0.3], status=pb.STATUS_SCALED, task_scale=0.5,
                                active_constraints=["damper:link2/branch"])
    state = step_state("planar3", request, response, stamp=12.5, skipped=4)
    assert (state.client_id, state.seq, state.stamp, state.skipped) == ("arm-1", 7, 12.5, 4)
    assert list(state.q) == list(request.q) and list(state.qdot) == [0.1, 0.2, 0.3]
    assert state.status == pb.STATUS_SCALED and state.task_scale == 0.5
    assert list(state.active_constraints) == ["damper:link2/branch"]
    assert not state.references[0].HasField("jacobian")


def test_publish_options_are_validated():
    with pytest.raises(QpredundError, match="publish rate"):
        PublishOptions(rate_hz=0.0)


def test_live_view_draws_the_states_of_a_running_server():
    pytest.importorskip("viser")
    from qpredund.remote import simulate_remote
    from qpredund.viewer import start_server as start_viewer
    from qpredund.viewer.live import LiveOptions, LiveView

    scenario = replace(load_scenario("paper"), duration=0.5)
    server = start_server("--workers", "1", "--publish-state")
    viewer = start_viewer("127.0.0.1", free_port())
    live = LiveView(viewer, LiveOptions((server.endpoint,), "qpredund", scenario))
    try:
        time.sleep(0.5)
        with Client(connect=[server.endpoint], timeout=10.0) as client:
            trace = simulate_remote(client, "planar3", scenario, "qp", "osqp", client_id="live")
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not (
                live.latest is not None and live.latest.seq and live.drawn
                and np.allclose(live.latest.q, trace.q[-2])):
            time.sleep(0.05)
        assert live.drawn >= 1 and live.received >= 1
        np.testing.assert_allclose(live.latest.q, trace.q[-2])   # the last step's state
        assert set(live.view.link_names) == {"link1", "link2", "link3"}
        assert live.view.obstacle_nodes == [f"/world/obstacles/{o.id}" for o in scenario.obstacles]
    finally:
        live.close()
        viewer.stop()
        assert server.stop() == 0


def test_spawned_live_viewer_prints_its_url_and_serves_its_page():
    """What `qpredund demo` starts: `qpredund view --connect` as a child process."""
    pytest.importorskip("viser")
    import urllib.request

    from qpredund.viewer import spawn_viewer

    server = start_server("--workers", "1", "--publish-state")
    process, url = spawn_viewer(["--connect", server.endpoint, "--scenario", "paper", "--robot",
                                 "planar3", "--port", str(free_port()), "--duration", "60"])
    try:
        assert url is not None and url.startswith("http://127.0.0.1:")
        with urllib.request.urlopen(url, timeout=20) as reply:
            page = reply.read().decode("utf-8", "replace")
        assert reply.status == 200 and "<title>Viser</title>" in page
    finally:
        process.terminate()
        assert process.wait(20) == 0               # SIGTERM: a clean stop
        assert server.stop() == 0


def test_live_view_draws_a_published_world_and_the_server_side_references(tmp_path):
    """A request naming a World (a branch and a point cloud of leaves) with server-side
    references: the state says which world (and stamp) the reply used and carries the server's
    references; the live view draws that world's obstacles, the cloud as points."""
    pytest.importorskip("viser")
    from qpredund.geometry import Circle, PointCloud
    from qpredund.viewer import start_server as start_viewer
    from qpredund.viewer.live import LiveOptions, LiveView

    config = tmp_path / "serve.toml"
    config.write_text('[worlds]\nmax_age = 30.0\nframe = "base"\n\n[[robots]]\nname = "planar3"\n'
                      'kind = "planar"\nlink_lengths = [1.0, 1.0, 1.0]\n')
    server = start_server("--workers", "1", "--publish-state", config=config)
    viewer = start_viewer("127.0.0.1", free_port())
    live = LiveView(viewer, LiveOptions((server.endpoint,), "qpredund", None, "planar3"))
    rng = np.random.default_rng(4)
    cloud = PointCloud(np.array([-0.6, 0.6]) + rng.normal(0.0, 0.05, (200, 2)), 0.01,
                       id="leaves", flexible=True, max_impact_speed=0.05, label="leaf")
    try:
        with Client(connect=[server.endpoint], timeout=5.0) as client:
            sent = client.world_publisher("canopy").publish(
                [Circle([-0.6, 1.2], 0.1, id="branch"), cloud])
            request = model_request("planar3", [3.0, -1.4, 0.3], [0.1, 0.0], None, seq=7)
            law = request.references.from_obstacles
            law.d_influence, law.d_safe, law.v_max = 1.5, 0.05, 0.3
            request.world = "canopy"
            deadline = time.monotonic() + 20
            response = None
            while time.monotonic() < deadline:     # until the server holds the world
                try:
                    response = client.solve(request)
                    break
                except Exception:  # noqa: BLE001 - "unknown world" until it arrives
                    time.sleep(0.1)
            assert response is not None and response.world_stamp == sent.stamp
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline and not (
                    live.drawn and live.view.obstacle_nodes
                    and "at the reply" in live.caption.content):  # drawn, then captioned
                time.sleep(0.05)
        state = live.latest
        assert state.world == "canopy" and state.world_stamp == sent.stamp
        assert state.world_seq == sent.seq and state.world_age == response.world_age
        assert 0.0 <= state.world_age < 30.0  # s since the server received it, its own clock
        assert (f"world canopy seq {sent.seq} (stamp {sent.stamp:.3f} s, age "
                f"{state.world_age:.3f} s at the reply)") in live.caption.content
        assert [t.point for t in state.references] == [t.point for t in response.references]
        np.testing.assert_array_equal(state.references[0].velocity,
                                      response.references[0].velocity)
        assert live.view.obstacle_nodes == ["/world/obstacles/branch", "/world/obstacles/leaves"]
    finally:
        live.close()
        viewer.stop()
        assert server.stop() == 0
