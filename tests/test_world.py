"""The world model (issue 16, item 2): published worlds are used, replaced, and refused when stale.

In process (:class:`WorldStore` with a fake clock, :class:`RequestHandler`) for the policies and the
rejections; through a real server for publishing, replacing, staleness and liveliness.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.client import Client, ServiceError, model_request
from qpredund.geometry import Circle, PointCloud
from qpredund.references import ReferenceLaw
from qpredund.robots import load_robot
from qpredund.service.config import Defaults, ConfigError, default_robots, parse_config
from qpredund.service.handlers import PoolCache, RequestHandler, ServedRobot
from qpredund.service.world import (WorldOptions, WorldStore, world_message, world_name_of_key)

from service_fixtures import start_server

PLANAR = next(e for e in default_robots() if e.name == "planar3")
Q = [3.0, -1.4, 0.3]
LAW = ReferenceLaw(1.5, 0.05, 0.3, "linear")


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def _request(world: str = "canopy") -> pb.SolveRequest:
    request = model_request("planar3", Q, [0.1, 0.0], None, seq=7)
    law = request.references.from_obstacles
    law.d_influence, law.d_safe, law.v_max = LAW.d_influence, LAW.d_safe, LAW.v_max
    request.world = world
    return request


def _expected(obstacles) -> dict:
    return LAW(load_robot(dict(PLANAR.spec)), Q, obstacles)


def _handler(options: WorldOptions, clock: Clock):
    store = WorldStore(options, wall_clock=clock, monotonic=clock)
    served = ServedRobot.load(PLANAR)
    handler = RequestHandler({"planar3": served}, Defaults(), 4, store)
    return store, lambda request: handler.solve(request.SerializeToString(), served, PoolCache())


def test_store_uses_replaces_and_ages():
    clock = Clock()
    store, solve = _handler(WorldOptions(max_age=0.5), clock)
    first = [Circle([-0.6, 0.6], 0.1, id="branch")]
    store.receive("canopy", world_message("canopy", first, stamp=clock.now).SerializeToString())
    response, ok = solve(_request())
    assert ok and response.world == "canopy" and response.world_stamp == 1000.0
    np.testing.assert_array_equal(response.references[0].velocity, _expected(first)["link1"])
    clock.now += 0.3
    second = [Circle([-1.2, 0.9], 0.1, id="branch")]
    store.receive("canopy", world_message("canopy", second, stamp=clock.now).SerializeToString())
    response, ok = solve(_request())
    assert ok and response.world_stamp == 1000.3
    np.testing.assert_array_equal(response.references[0].velocity, _expected(second)["link1"])
    assert not np.array_equal(_expected(first)["link1"], _expected(second)["link1"])
    clock.now += 0.51                       # older than max_age: refused, never silently used
    response, ok = solve(_request())
    assert not ok and response.status == pb.STATUS_INVALID_REQUEST
    assert "stale" in response.message and response.world_stamp == 1000.3 and response.seq == 7


def test_stale_world_at_rest_when_configured():
    clock = Clock()
    store, solve = _handler(WorldOptions(max_age=0.2, stale="rest"), clock)
    store.receive("canopy", world_message("canopy", [Circle([-0.6, 0.6], 0.1)],
                                          stamp=clock.now - 0.25).SerializeToString())
    response, ok = solve(_request())
    assert ok and response.status == pb.STATUS_SCALED and response.task_scale == 0.0
    assert list(response.qdot) == [0.0, 0.0, 0.0] and "commanding rest" in response.message


def test_age_counts_from_receipt_too():
    """A stamp from a clock running ahead cannot keep a world fresh: the receipt time ages it."""
    clock = Clock()
    store, solve = _handler(WorldOptions(max_age=0.5), clock)
    store.receive("canopy", world_message("canopy", [Circle([-0.6, 0.6], 0.1)],
                                          stamp=clock.now + 60.0).SerializeToString())
    assert solve(_request())[1]
    clock.now += 0.6
    response, ok = solve(_request())
    assert not ok and "stale" in response.message


@pytest.mark.parametrize("build, words", [
    (lambda: world_message("other", [], stamp=1000.0), "world.name"),
    (lambda: world_message("canopy", [], stamp=1000.0, frame="camera"), "world.frame"),
    (lambda: pb.World(name="canopy", frame="base"), "world.stamp"),
    (lambda: pb.World(name="canopy", frame="base", stamp=1000.0,
                      obstacles=[pb.Obstacle(id="x")]), "world.obstacles[0]"),
])
def test_a_rejected_world_replaces_the_held_one(build, words):
    clock = Clock()
    store, solve = _handler(WorldOptions(frame="base"), clock)
    store.receive("canopy", world_message("canopy", [Circle([-0.6, 0.6], 0.1)],
                                          stamp=clock.now).SerializeToString())
    assert store.names() == ["canopy"]
    store.receive("canopy", build().SerializeToString())
    response, ok = solve(_request())
    assert not ok and words in response.message, response.message
    assert store.names() == []


def test_unknown_world_and_duplicate_ids():
    clock = Clock()
    store, solve = _handler(WorldOptions(), clock)
    response, ok = solve(_request("nowhere"))
    assert not ok and response.message.startswith("world: no World 'nowhere'")
    store.receive("canopy", world_message("canopy", [Circle([-0.6, 0.6], 0.1, id="b")],
                                          stamp=clock.now).SerializeToString())
    request = _request()
    request.obstacles.add(id="b").circle.center[:] = [0.0, 2.0]
    request.obstacles[0].circle.radius = 0.1
    response, ok = solve(request)
    assert not ok and "'b' is also in world 'canopy'" in response.message


def test_world_options_in_the_config():
    config = parse_config({"worlds": {"max_age": 0.2, "stale": "rest", "frame": "base"}})
    assert config.worlds == WorldOptions(0.2, "rest", "base")
    for bad in ({"max_age": 0}, {"stale": "old"}, {"frames": "x"}):
        with pytest.raises(ConfigError, match="worlds"):
            parse_config({"worlds": bad})
    assert world_name_of_key("qpredund/worlds/canopy/obstacles") == "canopy"
    assert world_name_of_key("qpredund/worlds/a/b/obstacles") is None


def _wait(condition, timeout: float = 10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError("condition not met in time")


def test_published_world_through_a_server(tmp_path):
    config = tmp_path / "serve.toml"
    config.write_text('[worlds]\nmax_age = 2.0\nframe = "base"\n\n[[robots]]\nname = "planar3"\n'
                      'kind = "planar"\nlink_lengths = [1.0, 1.0, 1.0]\n')
    server = start_server("--workers", "1", config=config)
    try:
        with Client(connect=[server.endpoint], timeout=5.0) as client:
            publisher = client.world_publisher("canopy", frame="base")
            first = [Circle([-0.6, 0.6], 0.1, id="branch")]
            sent = publisher.publish(first)
            _wait(lambda: client.world_servers("canopy"))
            response = _wait(lambda: _reply(client, sent.stamp))
            np.testing.assert_array_equal(response.references[0].velocity,
                                          _expected(first)["link1"])
            second = [Circle([-1.2, 0.9], 0.1, id="branch")]
            sent = publisher.publish(second)
            response = _wait(lambda: _reply(client, sent.stamp))
            np.testing.assert_array_equal(response.references[0].velocity,
                                          _expected(second)["link1"])
            publisher.publish(second, stamp=time.time() - 10.0)
            with pytest.raises(ServiceError, match="stale"):
                _wait(lambda: _reply(client, -1.0))
            assert client.world_servers("nowhere") == []
            publisher.close()
    finally:
        assert server.stop() == 0


def _reply(client: Client, stamp: float):
    """The reply when it used the world of ``stamp`` (None: still the previous one)."""
    response = client.solve(_request())
    assert response.world == "canopy"
    return response if response.world_stamp == stamp else None


def test_a_point_cloud_world():
    """A depth camera's cloud as a world: the server's references are the law's on that cloud."""
    clock = Clock()
    store, solve = _handler(WorldOptions(), clock)
    rng = np.random.default_rng(4)
    cloud = PointCloud(np.array([-0.6, 0.6]) + rng.normal(0.0, 0.05, (500, 2)), 0.01,
                       id="leaves", flexible=True, max_impact_speed=0.05, label="leaf")
    store.receive("canopy", world_message("canopy", [cloud], stamp=clock.now).SerializeToString())
    response, ok = solve(_request())
    assert ok, response.message
    expected = _expected([cloud])
    for term in response.references:
        np.testing.assert_array_equal(term.velocity, expected[term.point])
    assert np.linalg.norm(expected["link1"]) > 0
