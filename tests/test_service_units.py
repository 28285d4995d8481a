"""The service's parts without Zenoh: configuration, model-mode requests, sessions, warm starts."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from qpredund import Controller, Problem
from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.client import model_request
from qpredund.examples import PAPER_THETA0, paper_example
from qpredund.result import Method, Solver
from qpredund.service.config import (ConfigError, Defaults, ServeConfig, default_robots,
                                     load_config, parse_config, server_zenoh_config)
from qpredund.service.handlers import PoolCache, RequestHandler, ServedRobot, SessionCache
from qpredund.step import build_problem
from qpredund.wire import request_from_problem

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def served() -> dict[str, ServedRobot]:
    return {entry.name: ServedRobot.load(entry) for entry in default_robots()}


@pytest.fixture()
def handler(served) -> RequestHandler:
    return RequestHandler(served, Defaults(), max_sessions=2)


# -- configuration ---------------------------------------------------------------------------------

def test_example_config_loads():
    config = load_config(REPO / "configs" / "serve.toml")
    assert config.prefix == "qpredund"
    names = [robot.name for robot in config.robots]
    assert "planar3" in names and "panda" in names
    for entry in config.robots:
        ServedRobot.load(entry)


def test_config_defaults_and_overrides(tmp_path):
    path = tmp_path / "serve.toml"
    path.write_text("""
prefix = "lab/arms"
workers = 3
[zenoh]
listen = ["tcp/127.0.0.1:9000"]
[defaults]
method = "closed-form"
velocity_scale = 0.5
[[robots]]
name = "two"
kind = "planar"
link_lengths = [1.0, 0.5]
qdot_max = 2.0
[[robots]]
name = "fast"
kind = "planar"
link_lengths = [1.0, 1.0, 1.0]
solver = "proxsuite"
velocity_scale = 1.0
""")
    config = load_config(path)
    assert config.prefix == "lab/arms" and config.workers == 3
    assert config.listen == ("tcp/127.0.0.1:9000",)
    two, fast = config.robots
    assert two.defaults.method is Method.CLOSED_FORM and two.defaults.velocity_scale == 0.5
    assert fast.defaults.solver is Solver.PROXSUITE and fast.defaults.velocity_scale == 1.0
    robot = ServedRobot.load(two)
    assert robot.robot.dof == 2 and np.allclose(robot.qdot_limit, [1.0, 1.0])
    info = robot.info()
    assert info.name == "two" and list(info.qdot_max) == [1.0, 1.0]
    overridden = config.with_overrides(listen=["tcp/127.0.0.1:9001"], workers=None, prefix="p")
    assert overridden.listen == ("tcp/127.0.0.1:9001",) and overridden.workers == 3
    assert overridden.prefix == "p"


@pytest.mark.parametrize("text, field", [
    ("prefx = 'x'", "prefx"),
    ("workers = 0", "workers"),
    ("prefix = 'a/*'", "prefix"),
    ("[zenoh]\nmode = 'bridge'", "mode"),
    ("[zenoh]\nlisten = 'tcp/127.0.0.1:1'", "zenoh.listen"),
    ("[defaults]\nmethod = 'magic'", "defaults.method"),
    ("[defaults]\nvelocity_scale = 2.0", "defaults.velocity_scale"),
    ("[[robots]]\nname = 'a/b'\nkind = 'planar'\nlink_lengths = [1.0]", "robots[0].name"),
    ("[[robots]]\nname = 'a'", "robots[0].kind"),
    ("[[robots]]\nname = 'a'\nkind = 'planar'\nlink_lengths = [1.0]\n"
     "[[robots]]\nname = 'a'\nkind = 'planar'\nlink_lengths = [1.0]", "twice"),
    ("robots = []", "robots"),
])
def test_config_errors_name_the_key(tmp_path, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
        load_config(path)


def test_config_not_toml(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("this is = = not toml")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(path)


def test_zenoh_config_defaults():
    import json
    config = server_zenoh_config(ServeConfig())
    assert json.loads(config.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    assert json.loads(config.get_json("scouting/gossip/enabled")) is False
    assert json.loads(config.get_json("mode")) == "peer"
    scouting = server_zenoh_config(ServeConfig(scout=True, mode="router"))
    assert json.loads(scouting.get_json("scouting/multicast/enabled")) is True
    assert json.loads(scouting.get_json("mode")) == "router"


def test_zenoh_config_file_keeps_its_settings(tmp_path):
    import json
    path = tmp_path / "z.json5"
    path.write_text('{ mode: "peer", listen: { endpoints: ["tcp/127.0.0.1:9100"] }, '
                    'queries_default_timeout: 1234 }')
    config = server_zenoh_config(ServeConfig(zenoh_config=path))
    assert json.loads(config.get_json("listen/endpoints")) == ["tcp/127.0.0.1:9100"]
    assert json.loads(config.get_json("queries_default_timeout")) == 1234
    config = server_zenoh_config(ServeConfig(zenoh_config=path, listen=("tcp/127.0.0.1:9101",)))
    assert json.loads(config.get_json("listen/endpoints")) == ["tcp/127.0.0.1:9101"]
    with pytest.raises(ConfigError, match="zenoh config"):
        server_zenoh_config(ServeConfig(zenoh_config=tmp_path / "missing.json5"))


def test_parse_config_without_robots_serves_the_defaults():
    config = parse_config({"defaults": {"solver": "proxsuite"}})
    assert [r.name for r in config.robots] == ["planar3", "panda"]
    assert all(r.defaults.solver is Solver.PROXSUITE for r in config.robots)


# -- model mode ------------------------------------------------------------------------------------

def _solve(handler, request, served=None, pools=None):
    return handler.solve(request.SerializeToString(), served, pools or PoolCache())


def test_model_mode_matches_a_local_solve(handler, served):
    planar = served["planar3"]
    refs = {"link1": [-0.02, 0.0], "link2": [-0.02, 0.01]}
    request = model_request("planar3", PAPER_THETA0, [0.1, 0.0], refs, {"link2": 0.5}, seq=9)
    response, ok = _solve(handler, request, planar)
    assert ok and response.status == pb.STATUS_OK and response.seq == 9
    problem = build_problem(planar.robot, PAPER_THETA0, refs, {"link2": 0.5}, [0.1, 0.0])
    expected = Controller().solve(problem)
    assert np.allclose(response.qdot, expected.qdot, atol=1e-9)


def test_model_mode_bounds_default_to_the_scaled_robot_limits(served):
    entry = default_robots()[0]
    from dataclasses import replace
    slow = ServedRobot.load(replace(entry, defaults=Defaults(velocity_scale=0.1)))
    handler = RequestHandler({"planar3": slow}, Defaults(), 4)
    request = model_request("planar3", PAPER_THETA0, [1.0, 0.0])
    response, ok = _solve(handler, request, slow)
    assert ok and response.status == pb.STATUS_SCALED
    assert np.max(np.abs(response.qdot)) <= 0.1 + 1e-9
    explicit = model_request("planar3", PAPER_THETA0, [1.0, 0.0], qdot_min=[-5] * 3,
                             qdot_max=[5] * 3)
    response, ok = _solve(handler, explicit, slow)
    assert ok and response.status == pb.STATUS_OK and response.task_scale == 1.0
    unbounded = RequestHandler({"planar3": ServedRobot.load(
        replace(entry, defaults=Defaults(use_velocity_limits=False)))}, Defaults(), 4)
    response, ok = _solve(unbounded, request, unbounded.robots["planar3"])
    assert ok and response.status == pb.STATUS_OK


def test_server_defaults_apply_to_unspecified_methods(served):
    handler = RequestHandler(served, Defaults(method=Method.CLOSED_FORM), 4)
    request = request_from_problem(paper_example(qdot_limit=0.03))
    request.method = pb.METHOD_UNSPECIFIED
    response, ok = _solve(handler, request)
    assert ok and "beyond their velocity bounds" in response.message  # the closed form ignores them
    request.method = pb.METHOD_QP
    response, ok = _solve(handler, request)
    assert ok and response.status == pb.STATUS_SCALED


@pytest.mark.parametrize("mutate, field", [
    (lambda r: r.q.pop(), "q"),
    (lambda r: r.ClearField("q"), "q: missing"),
    (lambda r: r.terms.add(point="nope", velocity=[0, 0], weight=1), "terms[1].point"),
    (lambda r: r.terms.add(point="", velocity=[0, 0], weight=1), "terms[1].point: empty"),
    (lambda r: r.terms.add(point="ee", velocity=[0, 0], weight=1), "end-effector"),
    (lambda r: r.terms.add(point="link1", velocity=[0, 0], weight=1), "appears twice"),
    (lambda r: r.terms[0].velocity.append(0.0), "terms[0].velocity"),
    (lambda r: setattr(r.terms[0], "weight", -1.0), "terms[0].weight"),
    (lambda r: setattr(r.terms[0], "weight", math.nan), "terms[0].weight"),
    (lambda r: r.terms[0].jacobian.data.extend([1.0, 2.0]), "terms[0].jacobian"),
    (lambda r: r.ee_jacobian.data.append(1.0), "ee_jacobian"),
    (lambda r: r.ee_velocity.append(0.0), "ee_velocity"),
    (lambda r: r.q.__setitem__(0, math.inf), "q[0]"),
    (lambda r: setattr(r, "robot", "panda"), "robot"),
    (lambda r: (r.qdot_min.extend([0.1] * 3), r.qdot_max.extend([0.0] * 3)), "qdot_min[0]"),
    (lambda r: setattr(r, "client_id", "x" * 300), "client_id"),
    (lambda r: setattr(r, "method", 42), "method"),
])
def test_model_mode_invalid_requests_name_the_field(handler, served, mutate, field):
    request = model_request("planar3", PAPER_THETA0, [0.1, 0.0], {"link1": [-0.02, 0.0]}, seq=3)
    mutate(request)
    response, ok = _solve(handler, request, served["planar3"])
    assert not ok and response.status == pb.STATUS_INVALID_REQUEST and response.seq == 3
    assert field in response.message


# -- sessions and warm starts ----------------------------------------------------------------------

def test_session_cache_is_bounded_lru():
    cache = SessionCache(2)
    a = cache.get("", "a")
    cache.get("", "b")
    assert cache.get("", "a") is a         # a is now the most recent
    cache.get("", "c")                     # evicts b
    assert ("", "b") not in cache and ("", "a") in cache and len(cache) == 2
    assert cache.evictions == 1
    assert cache.get("planar3", "a") is not a  # sessions are per robot


def test_client_id_requests_get_sessions_and_others_none(handler):
    request = request_from_problem(paper_example(), seq=1)
    _solve(handler, request)
    assert len(handler.sessions) == 0
    request.client_id = "robot-7"
    first, _ = _solve(handler, request)
    second, _ = _solve(handler, request)
    assert ("", "robot-7") in handler.sessions
    assert np.allclose(first.qdot, second.qdot, atol=1e-12)


@pytest.mark.parametrize("solver", ["osqp", "proxsuite"])
def test_clear_warm_start_keeps_answers_history_free(solver):
    warm = Controller("qp", solver)
    for limit in (None, 0.12, 0.05):
        warm.solve(paper_example(qdot_limit=limit))
    warm.clear_warm_start()
    problem = paper_example(ee_velocity=(0.05, 0.02), qdot_limit=0.2)
    cold = Controller("qp", solver).solve(problem)
    again = warm.solve(problem)
    assert np.allclose(again.qdot, cold.qdot, atol=1e-9)
    Controller("closed-form").clear_warm_start()  # no state: a no-op


def test_pools_per_robot_and_size_and_warm_up(handler, served):
    pools = PoolCache(capacity=3)
    handler.warm_up(pools)
    assert len(pools) == 2  # planar3 and panda, at their model-mode sizes
    request = model_request("planar3", PAPER_THETA0, [0.1, 0.0], {"link1": [-0.02, 0.0]})
    _solve(handler, request, served["planar3"], pools)
    assert len(pools) == 2  # the warmed-up pool was used
    _solve(handler, request_from_problem(paper_example()), None, pools)
    one_row = Problem((), [[1.0, 1.0, 1.0]], [0.1])
    _solve(handler, request_from_problem(one_row), None, pools)
    assert len(pools) == 3  # bounded: least recently used dropped
