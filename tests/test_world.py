"""The world model (issue 16, item 2; issue 32): published worlds are used, replaced only by newer
ones, checked against the server's clock, refused when stale or malformed.

In process (:class:`WorldStore` with fake clocks, :class:`RequestHandler`) for the rules; through a
real server (raw Zenoh puts, as a perception node or a hostile one would send them) for ordering,
clocks, bad input, the world listing and liveliness. Access control: tests/test_security.py.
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
from qpredund.service.world import (WorldOptions, WorldStore, world_key, world_message,
                                    world_name_of_key)

from reliability_helpers import probe_session
from service_fixtures import start_server

PLANAR = next(e for e in default_robots() if e.name == "planar3")
Q = [3.0, -1.4, 0.3]
LAW = ReferenceLaw(1.5, 0.05, 0.3, "linear")


class Clock:
    def __init__(self, now: float = 1000.0) -> None:
        self.now = now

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


def _handler(options: WorldOptions, clock: Clock, monotonic: Clock | None = None):
    store = WorldStore(options, wall_clock=clock, monotonic=monotonic or clock)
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
                                          stamp=clock.now, seq=4).SerializeToString())
    clock.now += 0.25
    response, ok = solve(_request())
    assert ok and response.status == pb.STATUS_SCALED and response.task_scale == 0.0
    assert list(response.qdot) == [0.0, 0.0, 0.0] and "commanding rest" in response.message
    assert (response.world, response.world_seq, response.world_age) == ("canopy", 4, 0.25)


def test_age_is_measured_on_the_servers_clock_from_receipt():
    """The age is the server's monotonic time since receipt: a stamp ahead (within the skew) does
    not keep a world fresh, and a step of the server's wall clock (NTP) does not age it."""
    wall, monotonic = Clock(), Clock(50.0)
    store, solve = _handler(WorldOptions(max_age=0.5), wall, monotonic)
    store.receive("canopy", world_message("canopy", [Circle([-0.6, 0.6], 0.1)],
                                          stamp=wall.now + 0.2).SerializeToString())
    wall.now += 100.0                     # the server's wall clock stepped: not an age
    monotonic.now += 0.4
    response, ok = solve(_request())
    assert ok and response.world_age == pytest.approx(0.4)
    monotonic.now += 0.2
    response, ok = solve(_request())
    assert not ok and "stale: received 0.600 s ago > max_age 0.5 s" in response.message
    assert response.world_age == pytest.approx(0.6) and response.world_stamp == 1000.2


def _world(name: str, x: float, stamp: float, seq: int) -> bytes:
    """A ``World`` payload: one branch at ``(x, 0.6)``."""
    return world_message(name, [Circle([x, 0.6], 0.1, id="branch")], stamp=stamp,
                         seq=seq).SerializeToString()


def _assert_used(response: pb.SolveResponse, stamp: float, seq: int, x: float) -> None:
    """``response`` was solved with the world ``(stamp, seq)`` of :func:`_world` with ``x``."""
    assert (response.world_stamp, response.world_seq) == (stamp, seq)
    np.testing.assert_array_equal(response.references[0].velocity,
                                  _expected([Circle([x, 0.6], 0.1)])["link1"])


def test_an_older_world_after_a_newer_one_is_dropped(caplog):
    """The issue's case: seq 2 stamped now, then seq 1 stamped 10 s earlier with the branch moved.
    The older one is dropped, counted and logged with both stamps; the answers use the newer."""
    clock = Clock()
    store, solve = _handler(WorldOptions(max_age=60.0), clock)
    assert store.receive("canopy", _world("canopy", -0.6, clock.now, 2)) is not None
    clock.now += 0.1
    with caplog.at_level("WARNING", logger="qpredund.service"):
        assert store.receive("canopy", _world("canopy", -1.2, clock.now - 10.0, 1)) is None
    assert "stamp 990.100000 seq 1 is not newer than the held stamp 1000.000000 seq 2" in caplog.text
    response, ok = solve(_request())
    assert ok
    _assert_used(response, 1000.0, 2, -0.6)
    status = store.status().worlds[0]
    assert (status.received, status.accepted, status.dropped, status.refused) == (2, 1, 1, 0)
    assert (status.seq, status.stamp, status.obstacles, status.usable) == (2, 1000.0, 1, True)


def test_order_is_stamp_then_seq():
    """Equal stamps: a higher seq is newer, an equal or lower one (a duplicate) is not; a later
    stamp is newer whatever its seq."""
    clock = Clock()
    store, _ = _handler(WorldOptions(max_age=60.0), clock)
    assert store.receive("canopy", _world("canopy", -0.6, 999.0, 5))
    assert store.receive("canopy", _world("canopy", -0.6, 999.0, 5)) is None      # a duplicate
    assert store.receive("canopy", _world("canopy", -0.6, 999.0, 4)) is None
    assert store.receive("canopy", _world("canopy", -0.6, 999.0, 6)).seq == 6
    assert store.receive("canopy", _world("canopy", -0.6, 999.5, 0)).seq == 0
    assert (store.accepted, store.dropped, store.refused) == (3, 2, 0)


def test_a_publisher_restarting_with_seq_0_is_accepted():
    """A perception node restarted: its seq starts again at 0, its stamp is current."""
    clock = Clock()
    store, solve = _handler(WorldOptions(max_age=0.5), clock)
    store.receive("canopy", _world("canopy", -0.6, clock.now, 41_000))
    clock.now += 0.3                      # the node restarts
    assert store.receive("canopy", _world("canopy", -1.2, clock.now, 0)) is not None
    response, ok = solve(_request())
    assert ok
    _assert_used(response, 1000.3, 0, -1.2)


def test_a_stamp_in_the_future_is_refused():
    """A stamp beyond now + skew is refused with both clocks; the held world is replaced by the
    error (requests naming it are refused until a valid world arrives); within the skew it is
    accepted. The skew is configurable; by default half of max_age."""
    clock = Clock()
    store, solve = _handler(WorldOptions(max_age=60.0), clock)
    store.receive("canopy", _world("canopy", -0.6, clock.now, 1))
    assert store.receive("canopy", _world("canopy", -1.2, clock.now + 3600.0, 2)) is None
    response, ok = solve(_request())
    assert not ok and response.status == pb.STATUS_INVALID_REQUEST
    assert ("world.stamp: 4600.000000 is 3600.000 s ahead of this server's clock (1000.000000, "
            "Unix s), more than skew 30 s") in response.message, response.message
    assert store.names() == [] and store.status().worlds[0].refused == 1
    assert store.receive("canopy", _world("canopy", -0.6, clock.now + 29.0, 3)) is not None
    assert solve(_request())[1]
    assert WorldOptions(max_age=0.5).clock_skew == 0.25
    strict, _ = _handler(WorldOptions(max_age=0.5, skew=0.0), clock)
    assert strict.receive("canopy", _world("canopy", -0.6, clock.now + 0.001, 1)) is None
    assert strict.receive("canopy", _world("canopy", -0.6, clock.now, 1)) is not None


def test_a_lagging_perception_clock():
    """A stamp 5 s in the past on arrival with max_age = 1: older than max_age + skew (1.5 s), so
    refused as stale on arrival, with both clocks. One 1.4 s behind is within the tolerance and
    accepted, aged from its receipt. With skew = 5 s configured for the known lag it is accepted."""
    clock = Clock()
    store, solve = _handler(WorldOptions(max_age=1.0), clock)
    assert store.receive("canopy", _world("canopy", -0.6, clock.now - 5.0, 1)) is None
    response, ok = solve(_request())
    assert not ok and ("world.stamp: 995.000000 is 5.000 s behind this server's clock "
                       "(1000.000000, Unix s) on arrival, more than max_age 1 s + skew 0.5 s: "
                       "stale on arrival") in response.message, response.message
    assert store.receive("canopy", _world("canopy", -0.6, clock.now - 1.4, 2)) is not None
    response, ok = solve(_request())
    assert ok and response.world_age == 0.0
    clock.now += 1.01
    assert "stale" in solve(_request())[0].message
    lenient, solve = _handler(WorldOptions(max_age=1.0, skew=5.0), clock)
    assert lenient.receive("canopy", _world("canopy", -0.6, clock.now - 5.0, 1)) is not None
    assert solve(_request())[1]
    assert lenient.status().worlds[0].lag == 5.0


@pytest.mark.parametrize("build, words", [
    (lambda: pb.World(name="canopy", frame="base", stamp=float("nan")), "world.stamp"),
    (lambda: pb.World(name="canopy", frame="base", stamp=-1.0), "world.stamp"),
    (lambda: pb.World(name="", frame="base", stamp=1000.0), "world.name: ''"),
    (lambda: pb.World(name="c*", frame="base", stamp=1000.0), "world.name: 'c*'"),
])
def test_bad_input_is_refused_and_counted(build, words):
    """A NaN or negative stamp, an empty name or one with wildcards: refused, counted; then the
    handler answers as before, and a valid world is used again."""
    clock = Clock()
    store, solve = _handler(WorldOptions(), clock)
    store.receive("canopy", _world("canopy", -0.6, clock.now, 1))
    assert store.receive("canopy", build().SerializeToString()) is None
    response, ok = solve(_request())
    assert not ok and words in response.message, response.message
    info = store.status()
    assert (info.received, info.accepted, info.refused) == (2, 1, 1)
    assert info.worlds[0].error == response.message and not info.worlds[0].usable
    assert store.receive("canopy", _world("canopy", -0.6, clock.now + 0.1, 2)) is not None
    assert solve(_request())[1]
    store.refuse_key("qpredund/worlds/*/obstacles")
    assert store.refused == 2 and [w.name for w in store.status().worlds] == ["canopy"]


@pytest.mark.parametrize("build, words", [
    (lambda: world_message("other", [], stamp=1000.0), "world.name"),
    (lambda: world_message("canopy", [], stamp=1000.0, frame=""), "world.frame: empty"),
    (lambda: world_message("canopy", [], stamp=1000.0, frame="camera"), "world.frame"),
    (lambda: pb.World(name="canopy", frame="base"), "world.stamp"),
    (lambda: pb.World(name="canopy", frame="base", stamp=1000.0,
                      obstacles=[pb.Obstacle(id="x")]), "world.obstacles[0]"),
])
def test_a_rejected_world_replaces_the_held_one(build, words):
    """A newer message that fails a check replaces the held world by its error."""
    clock = Clock()
    store, solve = _handler(WorldOptions(frame="base"), clock)
    store.receive("canopy", world_message("canopy", [Circle([-0.6, 0.6], 0.1)],
                                          stamp=clock.now - 0.1).SerializeToString())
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
    assert config.worlds.clock_skew == 0.1
    assert parse_config({"worlds": {"skew": 0.05}}).worlds.clock_skew == 0.05
    for bad in ({"max_age": 0}, {"stale": "old"}, {"frames": "x"}, {"skew": -1},
                {"skew": float("nan")}, {"skew": True}):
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
            # perception stops: the world ages on the server's clock from its receipt
            with pytest.raises(ServiceError, match=r"stale: received \d\.\d+ s ago > max_age 2 s"):
                _wait(lambda: _reply(client, -1.0))
            assert client.world_servers("nowhere") == []
            publisher.close()
            lagging = client.world_publisher("lagging", frame="base")
            lagging.publish(second, stamp=time.time() - 10.0)   # beyond max_age + skew
            request = _request("lagging")
            with pytest.raises(ServiceError, match="10.0.. s behind this server's clock"):
                _wait(lambda: _status(client, "lagging") and client.solve(request))
            lagging.close()
    finally:
        assert server.stop() == 0


@pytest.fixture(scope="module")
def world_server(tmp_path_factory):
    """A server keeping worlds for 60 s (the issue's set-up), planar3 only."""
    config = tmp_path_factory.mktemp("world-server") / "serve.toml"
    config.write_text('[worlds]\nmax_age = 60.0\n\n[[robots]]\nname = "planar3"\n'
                      'kind = "planar"\nlink_lengths = [1.0, 1.0, 1.0]\n')
    server = start_server("--workers", "1", config=config)
    try:
        yield server
    finally:
        assert server.stop() == 0


def _status(client: Client, name: str):
    """This server's WorldStatus of ``name`` (None: no message of that name yet)."""
    [info] = client.worlds()
    return next((world for world in info.worlds if world.name == name), None)


def _received(client: Client, name: str, count: int) -> None:
    """Wait until the server has taken ``count`` messages on the key of ``name``."""
    _wait(lambda: (_status(client, name) or pb.WorldStatus()).received >= count)


def test_older_after_newer_is_dropped_by_a_server(world_server):
    """The issue's repro with a raw Zenoh session: seq 2 stamped now, then seq 1 stamped now - 10 s
    with the branch moved. The answers keep using the first; the server counts one drop."""
    with Client(connect=[world_server.endpoint], timeout=5.0) as client, \
            probe_session([world_server.endpoint]) as raw:
        now = time.time()
        raw.put(world_key("order"), _world("order", -0.6, now, 2))
        _received(client, "order", 1)
        raw.put(world_key("order"), _world("order", -1.2, now - 10.0, 1))
        _received(client, "order", 2)
        _assert_used(client.solve(_request("order")), now, 2, -0.6)
        status = _status(client, "order")
        assert (status.accepted, status.dropped, status.refused, status.seq) == (1, 1, 0, 2)
        assert 0.0 <= status.age < 60.0 and status.obstacles == 1 and status.usable
    assert "stamp %.6f seq 1 is not newer than the held stamp %.6f seq 2" % (
        now - 10.0, now) in world_server.log


def test_future_stamp_refused_and_restart_accepted_by_a_server(world_server):
    """now + 1 h: refused (both clocks in the message), so the world is unusable; the publisher,
    restarted with seq 0 and a current stamp, is accepted and used."""
    with Client(connect=[world_server.endpoint], timeout=5.0) as client, \
            probe_session([world_server.endpoint]) as raw:
        raw.put(world_key("clock"), _world("clock", -0.6, time.time(), 7))
        raw.put(world_key("clock"), _world("clock", -1.2, time.time() + 3600.0, 8))
        _received(client, "clock", 2)
        with pytest.raises(ServiceError, match=r"ahead of this server's clock \(\d+\.\d+, Unix s\)"
                                               r", more than skew 30 s"):
            client.solve(_request("clock"))
        restarted = time.time()
        raw.put(world_key("clock"), _world("clock", -1.2, restarted, 0))
        _received(client, "clock", 3)
        _assert_used(client.solve(_request("clock")), restarted, 0, -1.2)
        status = _status(client, "clock")
        assert (status.received, status.accepted, status.dropped, status.refused) == (3, 2, 0, 1)


def test_bad_worlds_are_refused_and_counted_by_a_server(world_server):
    """NaN and negative stamps, an empty name, a name with wildcards (in the message, and in the
    key itself): each refused and counted; the server answers normally all along, and uses a
    valid world afterwards."""
    plain = model_request("planar3", Q, [0.1, 0.0], {"link1": [0.0, 0.01]}, seq=3)
    with Client(connect=[world_server.endpoint], timeout=5.0) as client, \
            probe_session([world_server.endpoint]) as raw:
        [before] = client.worlds()
        for message in (pb.World(name="bad", frame="base", stamp=float("nan")),
                        pb.World(name="bad", frame="base", stamp=-5.0),
                        pb.World(name="", frame="base", stamp=time.time()),
                        pb.World(name="b*", frame="base", stamp=time.time())):
            raw.put(world_key("bad"), message.SerializeToString())
        for key in ("qpredund/worlds/*/obstacles", "qpredund/worlds/**/obstacles"):
            raw.put(key, _world("bad", -0.6, time.time(), 1))
        _wait(lambda: client.worlds()[0].received >= before.received + 6)
        [after] = client.worlds()
        assert after.refused - before.refused == 6 and after.accepted == before.accepted
        assert _status(client, "bad").refused == 4
        assert client.solve(plain).status == pb.STATUS_OK
        with pytest.raises(ServiceError, match="world.name: 'b\\*' published on the key of"):
            client.solve(_request("bad"))
        stamp = time.time()
        raw.put(world_key("bad"), _world("bad", -0.6, stamp, 1))
        _received(client, "bad", 5)
        assert client.solve(_request("bad")).world_stamp == stamp
        assert client.solve(plain).status == pb.STATUS_OK


def test_the_worlds_listing(world_server, capsys):
    """``qpredund client --worlds``: per server its totals, per world its stamp, age, seq,
    obstacle count and counters."""
    from qpredund.cli import main

    with Client(connect=[world_server.endpoint], timeout=5.0) as client, \
            probe_session([world_server.endpoint]) as raw:
        stamp = time.time()
        raw.put(world_key("listed"), _world("listed", -0.6, stamp, 12))
        raw.put(world_key("listed"), _world("listed", -0.6, stamp, 11))
        _received(client, "listed", 2)
        [info] = client.worlds()
        assert [i.server_id for i in client.worlds(server=info.server_id)] == [info.server_id]
        assert client.worlds(server="nobody", timeout=1.0) == []
    assert main(["client", "--connect", world_server.endpoint, "--worlds"]) == 0
    out = capsys.readouterr().out
    assert f"server {info.server_id}: {info.received}" in out
    line = next(line.split() for line in out.splitlines() if line.startswith("  listed "))
    assert line[1] == f"{stamp:.6f}" and 0.0 <= float(line[2]) < 60.0
    assert line[3:] == ["12", "1", "1", "1", "0", "usable"]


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
