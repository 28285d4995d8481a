"""Constraints on the wire: raw-mode rows, model-mode obstacles and options, active_constraints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qpredund import Controller, Problem
from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.dispatch import ControllerPool, solve_request
from qpredund.errors import InvalidRequest
from qpredund.examples import PAPER_THETA0, paper_example
from qpredund.geometry import Capsule, Circle, Sphere
from qpredund.limits import ConstraintOptions
from qpredund.robots import PlanarArm
from qpredund.service.config import default_robots
from qpredund.service.handlers import ServedRobot, model_step
from qpredund.step import build_problem
from qpredund.wire import (constraint_options_from_proto, constraints_to_proto,
                           obstacle_to_proto, obstacles_from_proto, parse_json_request,
                           problem_from_request, request_constraint_options,
                           request_from_problem, response_from_result, response_to_json)

Q0 = list(PAPER_THETA0)


def rows_problem() -> Problem:
    base = paper_example(qdot_limit=1.0)
    return Problem(base.terms, base.ee_jacobian, base.ee_velocity, base.qdot_min, base.qdot_max,
                   inequality_matrix=[[0.0, 0.0, -1.0], [1.0, 0.0, 0.0]],
                   inequality_bound=[0.01, math.inf], inequality_labels=["cap3", "free1"])


# -- raw mode: G qd <= h ---------------------------------------------------------------------------

def test_raw_rows_round_trip_and_are_reported():
    problem = rows_problem()
    request = request_from_problem(problem)
    again = problem_from_request(pb.SolveRequest.FromString(request.SerializeToString()))
    np.testing.assert_array_equal(again.inequality_matrix, problem.inequality_matrix)
    np.testing.assert_array_equal(again.inequality_bound, problem.inequality_bound)
    assert again.inequality_labels == ("cap3", "free1")
    unconstrained = Controller().solve(paper_example(qdot_limit=1.0))
    assert unconstrained.qdot[2] < -0.01                 # so the row qd_3 >= -0.01 must bind
    response = solve_request(request, ControllerPool())
    assert response.status == pb.STATUS_OK
    assert list(response.active_constraints) == ["cap3"]
    assert response.qdot[2] == pytest.approx(-0.01, abs=1e-7)
    assert "activeConstraints" in response_to_json(response)


def _raw_with(**changes) -> pb.SolveRequest:
    request = request_from_problem(rows_problem())
    for name, value in changes.items():
        if name == "matrix":
            request.inequality_matrix.CopyFrom(value)
        elif name == "clear_matrix":
            request.ClearField("inequality_matrix")
        else:
            field = getattr(request, name)
            del field[:]
            field.extend(value)
    return request


@pytest.mark.parametrize("changes, message", [
    (dict(matrix=pb.Matrix(rows=2, cols=3, data=[0.0] * 5)), "inequality_matrix: rows \\* cols"),
    (dict(matrix=pb.Matrix(rows=2, cols=2, data=[0.0] * 4)), "inequality_matrix: has 2 columns"),
    (dict(matrix=pb.Matrix(rows=1, cols=3, data=[0.0, math.nan, 0.0]), inequality_bound=[1.0],
          inequality_labels=[]), "inequality_matrix: non-finite"),
    (dict(inequality_bound=[1.0]), "inequality_bound: has 1 values"),
    (dict(inequality_bound=[1.0, -math.inf]), "inequality_bound\\[1\\]"),
    (dict(inequality_bound=[math.nan, 1.0]), "inequality_bound\\[0\\]"),
    (dict(inequality_labels=["only one"]), "inequality_labels: has 1"),
    (dict(clear_matrix=True), "inequality_matrix: missing"),
])
def test_raw_rows_are_validated(changes, message):
    with pytest.raises(InvalidRequest, match=message):
        problem_from_request(_raw_with(**changes))
    response = solve_request(_raw_with(**changes), ControllerPool())
    assert response.status == pb.STATUS_INVALID_REQUEST


def test_raw_mode_rejects_obstacles_and_constraints():
    request = request_from_problem(paper_example())
    request.obstacles.add(id="b", circle=pb.Circle(center=[0.0, 1.0], radius=0.1))
    with pytest.raises(InvalidRequest, match="obstacles: model mode only"):
        problem_from_request(request)
    request = request_from_problem(paper_example())
    request.constraints.collision = True
    with pytest.raises(InvalidRequest, match="constraints: model mode only"):
        problem_from_request(request)


# -- obstacles and options -------------------------------------------------------------------------

def test_obstacles_round_trip():
    obstacles = (Sphere([0.1, 0.2, 0.3], 0.05, id="leaf", flexible=True, max_impact_speed=0.1),
                 Capsule([0, 0, 0], [0, 0, 1], 0.03, id="branch"),
                 Circle([1.0, 2.0], 0.2, id="disc"))
    again = obstacles_from_proto([obstacle_to_proto(o) for o in obstacles])
    for before, after in zip(obstacles, again):
        assert type(after) is type(before)
        assert (after.id, after.radius, after.flexible, after.max_impact_speed) == (
            before.id, before.radius, before.flexible, before.max_impact_speed)
        np.testing.assert_array_equal(after.core(), before.core())


@pytest.mark.parametrize("message, error", [
    (pb.Obstacle(id="x"), r"obstacles\[0\] \('x'\): no geometry"),
    (pb.Obstacle(id="x", sphere=pb.Sphere(center=[0, 0], radius=1)), "sphere.center: has 2"),
    (pb.Obstacle(id="x", circle=pb.Circle(center=[0, 0], radius=-1)), "radius"),
    (pb.Obstacle(id="x", capsule=pb.Capsule(a=[0, 0], b=[0, 0, 0], radius=1)), "both 2 or both 3"),
    (pb.Obstacle(id="x", circle=pb.Circle(center=[0, 0], radius=1), max_impact_speed=0.2),
     "max_impact_speed"),
    (pb.Obstacle(id="x", circle=pb.Circle(center=[0, math.inf], radius=1)), "non-finite"),
])
def test_obstacles_are_validated(message, error):
    with pytest.raises(InvalidRequest, match=error):
        obstacles_from_proto([message])


def test_duplicate_obstacle_ids_are_rejected():
    one = pb.Obstacle(id="x", circle=pb.Circle(center=[0, 0], radius=1))
    with pytest.raises(InvalidRequest, match=r"obstacles\[1\].*duplicate"):
        obstacles_from_proto([one, one])


def test_constraint_options_defaults_round_trip_and_validation():
    options = constraint_options_from_proto(pb.Constraints(collision=True))
    assert options.collision and not options.position_limits and options.qddot_max is None
    assert options.influence_distance == ConstraintOptions().influence_distance
    chosen = ConstraintOptions(safety_distance=0.0, damper_gain=0.2, qddot_max=[1.0, 2.0, 3.0],
                               qdot_previous=[0.1, 0.0, -0.1], dt=0.02, position_limits=False)
    again = constraint_options_from_proto(constraints_to_proto(chosen))
    for name in ("collision", "influence_distance", "safety_distance", "damper_gain", "dt",
                 "position_limits", "position_gain", "recovery_fraction", "link_radius"):
        assert getattr(again, name) == getattr(chosen, name), name
    np.testing.assert_array_equal(again.qddot_max, chosen.qddot_max)
    np.testing.assert_array_equal(again.qdot_previous, chosen.qdot_previous)
    with pytest.raises(InvalidRequest, match="constraints.damper_gain"):
        constraint_options_from_proto(pb.Constraints(damper_gain=-1.0))
    with pytest.raises(InvalidRequest, match="constraints.safety_distance"):
        constraint_options_from_proto(pb.Constraints(safety_distance=0.5))


def test_the_json_mapping_carries_obstacles_and_constraints():
    request = parse_json_request(
        '{"robot": "planar3", "q": [3.14159, -1.5708, 0], "eeVelocity": [0, 0],'
        ' "constraints": {"collision": true, "safetyDistance": 0.0},'
        ' "obstacles": [{"id": "b", "circle": {"center": [-0.85, 1.0], "radius": 0.05}}]}')
    assert request.constraints.HasField("safety_distance")
    assert not request.constraints.HasField("damper_gain")
    (obstacle,) = obstacles_from_proto(request.obstacles)
    assert isinstance(obstacle, Circle) and obstacle.id == "b"


# -- model mode ------------------------------------------------------------------------------------

def model_request_with_branch(**constraints) -> pb.SolveRequest:
    request = pb.SolveRequest(robot="planar3", q=Q0, ee_velocity=[0.0, 0.0])
    request.terms.add(point="link2", velocity=[1.0, 0.0], weight=1.0)
    request.obstacles.add(id="branch", circle=pb.Circle(center=[-0.85, 1.0], radius=0.05))
    request.constraints.CopyFrom(pb.Constraints(**constraints))
    return request


def _planar3() -> ServedRobot:
    return ServedRobot.load(default_robots()[0])


def test_request_constraints_match_the_library():
    robot = PlanarArm([1.0, 1.0, 1.0], name="planar3")
    request = model_request_with_branch(collision=True, position_limits=True)
    options = request_constraint_options(request, robot)
    assert options is not None and options.collision and options.position_limits
    wired = Problem.from_step(model_step(request, _planar3()))
    local = build_problem(robot, Q0, {"link2": [1.0, 0.0]}, {"link2": 1.0}, [0.0, 0.0],
                          obstacles=[Circle([-0.85, 1.0], 0.05, id="branch")],
                          constraints=ConstraintOptions(position_limits=True))
    assert local.inequality_count > 0
    assert wired.inequality_labels == local.inequality_labels
    np.testing.assert_array_equal(wired.inequality_bound, local.inequality_bound)
    np.testing.assert_array_equal(wired.inequality_matrix, local.inequality_matrix)


def test_model_mode_obstacles_need_constraints_and_the_right_dimension():
    served = _planar3()
    request = model_request_with_branch(collision=True)
    request.ClearField("constraints")
    assert request_constraint_options(request, served.robot) is None
    with pytest.raises(InvalidRequest, match="obstacles: given without constraints"):
        model_step(request, served)
    request = model_request_with_branch(collision=True)
    request.obstacles.add(id="ball", sphere=pb.Sphere(center=[0, 0, 0], radius=0.1))
    with pytest.raises(InvalidRequest, match="3-D"):
        model_step(request, served)
    request = model_request_with_branch(collision=False, qddot_max=[1.0, 2.0])
    with pytest.raises(InvalidRequest, match="constraints.qddot_max"):
        model_step(request, served)


def test_the_service_handler_applies_model_mode_constraints():
    from qpredund.service.config import Defaults, default_robots
    from qpredund.service.handlers import RequestHandler, ServedRobot

    served = {entry.name: ServedRobot.load(entry) for entry in default_robots()}
    handler = RequestHandler(served, Defaults(), max_sessions=2)
    pool = ControllerPool()
    free, ok = handler.solve(model_request_with_branch(collision=False).SerializeToString(),
                             served["planar3"], pool)
    assert ok and list(free.active_constraints) == []
    response, ok = handler.solve(model_request_with_branch(collision=True).SerializeToString(),
                                 served["planar3"], pool)
    assert ok and response.status == pb.STATUS_OK, response.message
    assert "damper:link2/branch" in response.active_constraints
    assert not np.allclose(response.qdot, free.qdot)
    bad = model_request_with_branch(collision=True, damper_gain=-1.0)
    response, ok = handler.solve(bad.SerializeToString(), served["planar3"], pool)
    assert not ok and response.status == pb.STATUS_INVALID_REQUEST
    assert "constraints.damper_gain" in response.message


def test_response_carries_active_constraints():
    result = Controller().solve(rows_problem())
    assert list(response_from_result(result).active_constraints) == ["cap3"]


def test_a_served_model_mode_request_with_an_obstacle():
    """Through a real ``qpredund serve`` (tests/service_fixtures.py): the Panda near a branch."""
    from qpredund.client import Client
    from qpredund.robots import panda_arm

    from service_fixtures import start_server

    robot = panda_arm()
    q = [0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8]
    segments = {name: (a, b) for name, a, b in robot.segments(q)}
    centre = 0.5 * (segments["panda_link4"][0] + segments["panda_link4"][1]) + [0.0, 0.0, 0.09]
    branch = Capsule(centre - [0, 0.3, 0], centre + [0, 0.3, 0], 0.05, id="branch")
    request = pb.SolveRequest(robot="panda", q=q, ee_velocity=[0.0, 0.0, 0.0], seq=7)
    request.terms.add(point="panda_link5", velocity=[0.0, 0.0, 1.0], weight=1.0)
    request.obstacles.append(obstacle_to_proto(branch))
    request.constraints.CopyFrom(pb.Constraints(collision=True, position_limits=True))
    with start_server("--workers", "1") as server:
        with Client(connect=[server.endpoint], timeout=10.0) as client:
            response = client.solve(request)
            request.ClearField("constraints")
            request.ClearField("obstacles")
            free = client.solve(request)
    assert response.status == pb.STATUS_OK, response.message
    assert any(label.startswith("damper:") and label.endswith("/branch")
               for label in response.active_constraints)
    assert list(free.active_constraints) == []
    # the served answer is the library's answer on the same problem
    local = Controller().solve(build_problem(robot, q, {"panda_link5": [0.0, 0.0, 1.0]},
                                             {"panda_link5": 1.0}, [0.0, 0.0, 0.0],
                                             obstacles=[branch],
                                             constraints=ConstraintOptions(position_limits=True)))
    np.testing.assert_allclose(response.qdot, local.qdot, atol=1e-6)
