"""Server-side references and whole remote runs (issue 16, items 1 and 4).

* The references the server computes from obstacles at ``q`` are the local reference law's, and so
  is the answer (in process, through :class:`RequestHandler`, no Zenoh).
* ``simulate_remote`` of ``harvest_panda`` (obstacles, server-side references, constraints) through
  a real server gives the local trace to 1e-9 rad (a shortened run: the first 1.6 s, which includes
  the scaled steps where the leaf's impact row binds).
"""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import numpy as np
import pytest

from qpredund import Controller, Problem, Term
from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.client import Client, model_request
from qpredund.geometry import Circle
from qpredund.references import ReferenceLaw
from qpredund.remote import (reference_request, serve_config_text, served_robot_table,
                             simulate_remote)
from qpredund.robots import load_robot
from qpredund.scenario import load_scenario
from qpredund.service.config import Defaults, RobotEntry, default_robots
from qpredund.service.handlers import PoolCache, RequestHandler, ServedRobot
from qpredund.service.world import WorldOptions
from qpredund.simulation import simulate
from qpredund.wire import obstacle_to_proto, request_from_problem

from service_fixtures import start_server


@pytest.fixture(scope="module")
def harvest():
    return load_scenario("harvest_panda")


@pytest.fixture(scope="module")
def served(harvest) -> ServedRobot:
    return ServedRobot.load(RobotEntry("harvest_panda", served_robot_table(harvest, "harvest_panda"),
                                       Defaults()))


def _request(scenario, q, ee_velocity, robot="harvest_panda", method="closed-form"):
    request = model_request(robot, list(q), list(ee_velocity), None, method=method,
                            qdot_min=scenario.velocity_floor.tolist(),
                            qdot_max=scenario.velocity_limit.tolist(), ee_weight=scenario.ee_weight)
    request.references.CopyFrom(reference_request(scenario))
    request.obstacles.extend(obstacle_to_proto(o) for o in scenario.obstacles)
    return request


def _solve(served, request):
    handler = RequestHandler({served.name: served}, Defaults(), 4)
    return handler.solve(request.SerializeToString(), served, PoolCache())


def _postures(scenario, count=6, seed=3):
    """q0, and postures between q0 and random joint positions (some near the canopy)."""
    rng = np.random.default_rng(seed)
    robot = scenario.robot
    postures = [scenario.q0]
    for _ in range(count):
        target = rng.uniform(robot.q_min, robot.q_max)
        postures.append(scenario.q0 + rng.uniform(0.1, 0.6) * (target - scenario.q0))
    return postures


@pytest.mark.parametrize("method", ["closed-form", "qp"])
def test_server_references_equal_the_local_law(harvest, served, method):
    ee_velocity = np.array([0.02, -0.01, 0.005])
    pushed = 0
    for q in _postures(harvest):
        response, ok = _solve(served, _request(harvest, q, ee_velocity, method=method))
        assert ok, response.message
        local = harvest.references(q)
        assert [t.point for t in response.references] == list(harvest.law_points)
        for term in response.references:
            np.testing.assert_array_equal(term.velocity, local[term.point])
            assert term.weight == harvest.weights.get(term.point, 1.0)
        pushed += sum(np.linalg.norm(v) > 0 for v in local.values())
        expected = Controller(method).solve(harvest.build_problem(q, ee_velocity))
        np.testing.assert_allclose(response.qdot, expected.qdot, rtol=0, atol=1e-12)
    assert pushed > 0, "no posture came within d_influence of an obstacle: the test tests nothing"


def test_server_references_planar_defaults_and_weights():
    """Default points (all but ee and its alias link3), a weight, a speed limit, the profile."""
    entry = next(e for e in default_robots() if e.name == "planar3")
    planar = ServedRobot.load(entry)
    robot = load_robot(dict(entry.spec))
    q = [3.0, -1.4, 0.3]
    obstacle = Circle([-0.6, 0.6], 0.1, id="branch")
    request = model_request("planar3", q, [0.1, 0.0], None)
    law = request.references.from_obstacles
    law.d_influence, law.d_safe, law.v_max, law.profile = 1.5, 0.05, 0.3, "smoothstep"
    law.point_speed_limits["link1"] = 0.1
    request.references.weights["link2"] = 2.5
    request.obstacles.append(obstacle_to_proto(obstacle))
    response, ok = _solve(planar, request)
    assert ok, response.message
    expected = ReferenceLaw(1.5, 0.05, 0.3, "smoothstep", {"link1": 0.1})(robot, q, [obstacle])
    assert [t.point for t in response.references] == ["link1", "link2"]
    for term in response.references:
        np.testing.assert_array_equal(term.velocity, expected[term.point])
    assert [t.weight for t in response.references] == [1.0, 2.5]
    assert 0 < np.linalg.norm(response.references[0].velocity) <= 0.1 + 1e-15


@pytest.mark.parametrize("change, field", [
    (lambda r: r.terms.add(point="panda_link3", velocity=[0, 0, 0]), "terms"),
    (lambda r: r.references.points.append("ee"), "references.points[7]"),
    (lambda r: r.references.points.append("nowhere"), "references.points[7]"),
    (lambda r: r.references.points.append("panda_link3"), "references.points[7]"),
    (lambda r: r.references.weights.__setitem__("panda_link3", -1.0), "references.weights"),
    (lambda r: setattr(r.references.from_obstacles, "d_safe", 0.5),
     "references.from_obstacles.d_safe"),
    (lambda r: setattr(r.references.from_obstacles, "profile", "cubic"),
     "references.from_obstacles.profile"),
    (lambda r: r.references.from_obstacles.point_speed_limits.__setitem__("ee", 0.1),
     "references.from_obstacles.point_speed_limits"),
    (lambda r: r.references.ClearField("from_obstacles"), "references.from_obstacles"),
])
def test_server_reference_errors_name_the_field(harvest, served, change, field):
    request = _request(harvest, harvest.q0, [0.0, 0.0, 0.0])
    change(request)
    response, ok = _solve(served, request)
    assert not ok and response.status == pb.STATUS_INVALID_REQUEST
    assert response.message.startswith(field), response.message


def test_obstacles_need_a_user(harvest, served):
    request = _request(harvest, harvest.q0, [0.0, 0.0, 0.0])
    request.ClearField("references")
    response, ok = _solve(served, request)
    assert not ok and response.message.startswith("obstacles: given without constraints or "
                                                  "references"), response.message


def test_world_needs_a_store(harvest, served):
    request = _request(harvest, harvest.q0, [0.0, 0.0, 0.0])
    request.world = "canopy"
    response, ok = _solve(served, request)
    assert not ok and response.message.startswith("world:"), response.message


@pytest.fixture(scope="module")
def harvest_server(tmp_path_factory, harvest):
    path = tmp_path_factory.mktemp("serve") / "serve.toml"
    path.write_text(serve_config_text({"harvest_panda": harvest},
                                      worlds=WorldOptions(max_age=1.0, frame="base")))
    server = start_server("--workers", "1", config=path)
    try:
        yield server
    finally:
        server.stop()


def test_remote_harvest_equals_local(harvest, harvest_server):
    """Obstacles, server-side references and constraints travel: the traces agree to 1e-9 rad."""
    short = replace(harvest, duration=1.6)
    local = simulate(short, "qp", "osqp", progress=False)
    assert local.constraint_steps(), "no constraint row bound in the shortened run"
    with Client(connect=[harvest_server.endpoint], timeout=10.0) as client:
        remote = simulate_remote(client, "harvest_panda", short, "qp", "osqp",
                                 client_id="test-harvest")
        by_client = simulate_remote(client, "harvest_panda", replace(short, duration=0.3),
                                    "qp", "osqp", client_id="test-harvest-client",
                                    references="client")
    gap = float(np.max(np.abs(remote.q - local.q)))
    assert gap <= 1e-9, gap
    assert [s.value for s in remote.status] == [s.value for s in local.status]
    assert remote.active_constraints == local.active_constraints
    assert float(np.max(np.abs(by_client.q - local.q[:by_client.q.shape[0]]))) <= 1e-9


def test_remote_harvest_through_a_world(harvest, harvest_server):
    """The canopy comes from a world that perception republishes at 20 Hz; the run names it."""
    short = replace(harvest, duration=0.4)
    local = simulate(short, "qp", "osqp", progress=False)
    stop = threading.Event()
    with Client(connect=[harvest_server.endpoint], timeout=10.0) as client:
        publisher = client.world_publisher("canopy", frame="base")

        def perceive() -> None:
            for _ in range(2000):           # bounded: at most 100 s
                publisher.publish(harvest.obstacles)
                if stop.wait(0.05):
                    return
        thread = threading.Thread(target=perceive, daemon=True)
        thread.start()
        try:
            deadline = time.monotonic() + 10.0
            while not client.world_servers("canopy") and time.monotonic() < deadline:
                time.sleep(0.05)
            remote = simulate_remote(client, "harvest_panda", short, "qp", "osqp",
                                     client_id="test-harvest-world", world="canopy")
        finally:
            stop.set()
            thread.join(5.0)
            publisher.close()
    assert float(np.max(np.abs(remote.q - local.q))) <= 1e-9


@pytest.mark.parametrize("field", ["world", "references"])
def test_scene_fields_are_model_mode_only(served, field):
    problem = Problem(terms=(Term(jacobian=np.eye(2), velocity=[0.0, 0.0]),),
                      ee_jacobian=np.eye(2), ee_velocity=[0.1, 0.0])
    request = request_from_problem(problem)
    if field == "world":
        request.world = "canopy"
    else:
        request.references.from_obstacles.d_influence = 0.2
    handler = RequestHandler({served.name: served}, Defaults(), 4)
    response, ok = handler.solve(request.SerializeToString(), None, PoolCache())
    assert not ok and response.message.startswith(f"{field}:"), response.message


def test_the_world_loop_example_with_point_clouds():
    """Perception publishes the canopy as point clouds; the remote run equals the local one."""
    import re
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "clients" / "python" / "world_loop.py"
    done = subprocess.run([sys.executable, str(script), "--spawn", "--cloud", "2000",
                           "--duration", "0.5", "--rate", "20"],
                          capture_output=True, text=True, timeout=240, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    gap = re.search(r"max \|q\| gap to the local run on the same obstacles: (\S+) rad", done.stdout)
    assert gap and float(gap.group(1)) <= 1e-9, done.stdout
    assert "1998 points in 3 clouds" in done.stdout, done.stdout   # 2000 // 3 per kind
