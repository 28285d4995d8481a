"""Per-link capsule radii: a table by link segment name, in the library, in scenario TOML and on the wire."""

from __future__ import annotations

import numpy as np
import pytest

from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.errors import InvalidRequest, InvalidScenario
from qpredund.examples import PAPER_THETA0
from qpredund.geometry import Circle, Sphere, clearances
from qpredund.limits import ConstraintOptions
from qpredund.problem import Problem
from qpredund.robots import PlanarArm, load_robot
from qpredund.scenario import load_scenario, parse_scenario
from qpredund.service.config import default_robots
from qpredund.service.handlers import ServedRobot, model_step
from qpredund.step import build_problem
from qpredund.wire import (constraint_options_from_proto, constraints_to_proto,
                           request_constraint_options)

Q0 = list(PAPER_THETA0)


def test_a_link_radius_replaces_the_common_radius_for_that_link_only() -> None:
    robot = PlanarArm([1.0, 1.0, 1.0])
    branch = [Circle([-0.85, 1.0], 0.05, id="branch")]
    thin = {c.segment: c.distance for c in clearances(robot, Q0, branch, 0.02)}
    fat = {c.segment: c.distance for c in clearances(robot, Q0, branch, 0.02, {"link2": 0.12})}
    assert fat["link2"] == pytest.approx(thin["link2"] - 0.10, abs=1e-12)
    assert fat["link1"] == thin["link1"] and fat["link3"] == thin["link3"]
    with pytest.raises(InvalidScenario, match="link_radii.link9: not a link segment"):
        clearances(robot, Q0, branch, 0.0, {"link9": 0.1})


def test_a_fat_hand_gets_a_damper_row_a_thin_one_does_not() -> None:
    """The Panda's hand is ~20 cm wide: a 10 cm radius on the last segment alone brings a branch
    6 cm beyond a thin wrist within the influence distance."""
    panda = load_robot({"kind": "panda"})
    q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    name, start, end = panda.segments(q)[-1]
    ball = Sphere(end + np.array([0.0, 0.0, -0.22]), 0.01, id="twig")
    options = ConstraintOptions(position_limits=False, influence_distance=0.15, link_radius=0.02)
    thin = build_problem(panda, q, {}, {}, [0.0, 0.0, 0.0], obstacles=[ball], constraints=options)
    fat = build_problem(panda, q, {}, {}, [0.0, 0.0, 0.0], obstacles=[ball],
                        constraints=ConstraintOptions(position_limits=False,
                                                      influence_distance=0.15, link_radius=0.02,
                                                      link_radii={name: 0.10}))
    row = fat.inequality_labels.index(f"damper:{name}/twig")
    assert thin.inequality_labels[row] == f"damper:{name}/twig"
    assert thin.inequality_bound[row] == np.inf          # 0.19 m away: beyond d_i, no bound
    # d = 0.22 - 0.01 - 0.10 = 0.11 m: xi (d - d_s) / (d_i - d_s) with the defaults xi, d_s
    xi, d_s = options.damper_gain, options.safety_distance
    assert fat.inequality_bound[row] == pytest.approx(xi * (0.11 - d_s) / (0.15 - d_s), rel=1e-9)
    others = [k for k in range(len(fat.inequality_labels)) if k != row]
    np.testing.assert_array_equal(fat.inequality_bound[others], thin.inequality_bound[others])


def test_options_validate_radii() -> None:
    with pytest.raises(InvalidScenario, match="constraints.link_radii.link2: must be finite and >= 0"):
        ConstraintOptions(link_radii={"link2": -0.1})
    with pytest.raises(InvalidScenario, match="expected a table"):
        ConstraintOptions(link_radii=[0.1])
    options = ConstraintOptions(link_radii={"link2": 0.1})
    with pytest.raises(TypeError):
        options.link_radii["link2"] = 0.3   # read-only


def test_radii_round_trip_on_the_wire_and_are_checked_against_the_robot() -> None:
    options = ConstraintOptions(link_radius=0.01, link_radii={"link2": 0.1, "link3": 0.05})
    message = pb.Constraints.FromString(constraints_to_proto(options).SerializeToString())
    assert [(r.link, r.radius) for r in message.link_radii] == [("link2", 0.1), ("link3", 0.05)]
    assert dict(constraint_options_from_proto(message).link_radii) == {"link2": 0.1, "link3": 0.05}
    message.link_radii.add(link="link2", radius=0.2)
    with pytest.raises(InvalidRequest, match=r"link_radii\[2\]: link 'link2' twice"):
        constraint_options_from_proto(message)
    robot = PlanarArm([1.0, 1.0, 1.0], name="planar3")
    served = ServedRobot.load(default_robots()[0])      # the same planar3, served
    request = pb.SolveRequest(robot="planar3", q=Q0, ee_velocity=[0.0, 0.0])
    request.constraints.CopyFrom(pb.Constraints(collision=True))
    request.constraints.link_radii.add(link="forearm", radius=0.1)
    with pytest.raises(InvalidRequest, match="'forearm' is not a link segment of robot 'planar3'"):
        request_constraint_options(request, robot)
    with pytest.raises(InvalidRequest, match="'forearm' is not a link segment of robot 'planar3'"):
        model_step(request, served)
    request.constraints.link_radii[0].link = "link2"
    request.obstacles.add(id="branch", circle=pb.Circle(center=[-0.85, 1.0], radius=0.05))
    wired = Problem.from_step(model_step(request, served))
    local = build_problem(robot, Q0, {}, {}, [0.0, 0.0],
                          obstacles=[Circle([-0.85, 1.0], 0.05, id="branch")],
                          constraints=ConstraintOptions(position_limits=False,
                                                        link_radii={"link2": 0.1}))
    assert wired.inequality_count > 0
    np.testing.assert_array_equal(wired.inequality_matrix, local.inequality_matrix)
    np.testing.assert_array_equal(wired.inequality_bound, local.inequality_bound)


def test_scenario_link_radii_reach_the_constraints_and_are_checked() -> None:
    base = load_scenario("harvest_panda")
    data = _harvest_data()
    data["link_radii"] = {"panda_link7": 0.1}
    scenario = parse_scenario(data, base_dir=base.source_path.parent)
    assert dict(scenario.link_radii) == {"panda_link7": 0.1}
    assert dict(scenario.constraints.link_radii) == {"panda_link7": 0.1}
    assert dict(scenario.with_constraints(ConstraintOptions()).constraints.link_radii) == {
        "panda_link7": 0.1}
    data["link_radii"] = {"panda_hand": 0.1}
    with pytest.raises(InvalidScenario, match="link_radii.panda_hand: not a link segment"):
        parse_scenario(data, base_dir=base.source_path.parent)


def _harvest_data() -> dict:
    import tomllib
    from importlib import resources

    text = resources.files("qpredund.scenarios").joinpath("harvest_panda.toml").read_text()
    return tomllib.loads(text)


def test_a_served_robot_carries_its_own_radii() -> None:
    """[[robots]] link_radii: the robot's radii, in RobotInfo and used by model-mode rows, a
    request's link_radii still winning for the links it names."""
    from qpredund.service.config import parse_config
    from qpredund.service.handlers import ServedRobot

    config = parse_config({"robots": [{"name": "panda", "kind": "panda",
                                       "link_radii": {"panda_link7": 0.1}}]})
    served = ServedRobot.load(config.robots[0])
    assert [(r.link, r.radius) for r in served.info().link_radii] == [("panda_link7", 0.1)]
    panda = served.robot
    q = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    ball = [Sphere(panda.segments(q)[-1][2] + [0.0, 0.0, -0.2], 0.01, id="twig")]
    own = {c.segment: c.distance for c in clearances(panda, q, ball, 0.02)}
    plain = {c.segment: c.distance for c in clearances(load_robot({"kind": "panda"}), q, ball, 0.02)}
    assert own["panda_link7"] == pytest.approx(plain["panda_link7"] - 0.08, abs=1e-12)
    assert own["panda_link4"] == plain["panda_link4"]
    asked = {c.segment: c.distance
             for c in clearances(panda, q, ball, 0.02, {"panda_link7": 0.0})}
    assert asked["panda_link7"] == pytest.approx(plain["panda_link7"] + 0.02, abs=1e-12)
    with pytest.raises(InvalidScenario, match="link_radii.panda_hand: not a link segment"):
        load_robot({"kind": "panda", "link_radii": {"panda_hand": 0.1}})
    with pytest.raises(InvalidScenario, match="must be a finite number >= 0"):
        load_robot({"kind": "panda", "link_radii": {"panda_link7": -1}})
