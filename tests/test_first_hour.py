"""Issue 17, "the first hour with your own arm": a stock UR5 (configs/ur5.urdf) as a new user meets it."""

from __future__ import annotations

import copy
import logging
import tomllib
from pathlib import Path

import numpy as np
import pytest

from qpredund import Controller
from qpredund.errors import InvalidScenario
from qpredund.robots import PinocchioArm
from qpredund.robots.observability import unseen_joints
from qpredund.scenario import load_scenario, parse_scenario
from qpredund.step import build_problem

from step_helpers import constrained_problem

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
UR5_URDF = CONFIGS / "ur5.urdf"
STOCK_FRAMES = ("upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link")
Q_HOME = np.radians([0.0, -90.0, 90.0, -90.0, -90.0, 0.0])


def stock_ur5(**options) -> PinocchioArm:
    return PinocchioArm(UR5_URDF, ee_frame="tool0", control_frames=STOCK_FRAMES, name="ur5",
                        **options)


def scene_data(**changes) -> dict:
    data = tomllib.loads((CONFIGS / "ur5_branch.toml").read_text())
    data = copy.deepcopy(data)
    for key, value in changes.items():
        section, _, name = key.partition("__")
        if name:
            data[section][name] = value
        else:
            data[section] = value
    return data


def stock_scene(**changes):
    """ur5_branch with the UR5's own frames only (no tool_tip): wrist_3_joint unseen."""
    data = scene_data(robot__control_frames=list(STOCK_FRAMES), **changes)
    data.pop("weights")
    return parse_scenario(data, base_dir=CONFIGS)


# -- 1. a singular arm is reported ----------------------------------------------------------------


def test_unseen_joints_of_the_stock_ur5_is_wrist_3():
    robot = stock_ur5()
    assert unseen_joints(robot) == ("wrist_3_joint",)
    assert unseen_joints(robot, Q_HOME) == ("wrist_3_joint",)
    fixed = PinocchioArm(UR5_URDF, ee_frame="tool0", control_frames=STOCK_FRAMES + ("tool_tip",))
    assert unseen_joints(fixed) == ()
    # a pose task's angular rows see the wrist's rotation
    assert unseen_joints(stock_ur5(ee_task="pose")) == ()


def test_singular_message_names_the_joint_index_and_the_fix():
    robot = stock_ur5()
    refs = {p: [0.0, 0.0, 0.01] for p in STOCK_FRAMES}
    problem = build_problem(robot, Q_HOME, refs, {}, [0.0, 0.0, -0.05])
    result = Controller("closed-form").solve(problem)
    assert result.status.value == "singular"
    assert "joint index(es) 5" in result.message and "control point off their axes" in result.message
    assert Controller("qp").solve(problem).qdot is not None  # the bounded QP still answers


def test_served_robot_names_unseen_joints_in_info_message_and_log(caplog):
    from qpredund import messages
    from qpredund.service.config import Defaults, RobotEntry, ServeConfig
    from qpredund.service.handlers import PoolCache, RequestHandler, ServedRobot
    from qpredund.service.server import Server

    spec = {"kind": "urdf", "path": str(UR5_URDF), "ee_frame": "tool0",
            "control_frames": list(STOCK_FRAMES)}
    entry = RobotEntry("ur5", spec, Defaults())
    served = ServedRobot.load(entry)
    info = served.info()
    assert list(info.unseen_joints) == ["wrist_3_joint"] and info.ee_frame == "tool0"
    handler = RequestHandler({"ur5": served}, Defaults(), 4)
    request = messages.SolveRequest(robot="ur5", q=Q_HOME.tolist(), ee_velocity=[0, 0, -0.05],
                                    method=messages.METHOD_CLOSED_FORM)
    response, ok = handler.solve(request.SerializeToString(), served, PoolCache())
    assert ok and response.status == messages.STATUS_SINGULAR
    assert "wrist_3_joint" in response.message and "control point off" in response.message
    with caplog.at_level(logging.WARNING, logger="qpredund.service"):
        Server(ServeConfig(robots=(entry,)))
    assert any("wrist_3_joint" in r.getMessage() and r.levelno == logging.WARNING
               for r in caplog.records)


def test_a_run_with_unanswered_steps_is_trouble_in_every_table_and_the_json():
    from qpredund.experiments.compare import compare, format_rows
    from qpredund.experiments.scenes import compare_scene, format_scene_rows

    scenario = stock_scene(duration=0.3, path__times=[0.0, 0.3])
    rows = compare(scenario)
    closed = next(r for r in rows if r["method"] == "METHOD_CLOSED_FORM")
    # held still, the path clock never advances: the run goes on to its step cap, no step answered
    assert not closed["path_done"]
    assert closed["unanswered_steps"] == round(closed["duration_s"] / scenario.dt) >= scenario.steps
    assert any("held still" in reason for reason in closed["trouble"])
    assert "held still" in format_rows(rows)
    scene = compare_scene(scenario)
    first = scene[0]
    assert first["unanswered_steps"] == round(first["duration_s"] / scenario.dt) and first["trouble"]
    table = format_scene_rows(scene)
    assert "held still" in table.splitlines()[2]


# -- 4. the scenario format --------------------------------------------------------------------------


def test_builtin_scenarios_still_load():
    from qpredund.scenario import builtin_names
    for name in builtin_names():
        scenario = load_scenario(name)
        assert np.linalg.norm(scenario.path(0.0)[0] - scenario.robot.ee_pose(scenario.q0)) < 1e-3


def test_start_waypoint_is_fk_of_q0():
    scenario = load_scenario(CONFIGS / "ur5_branch.toml")
    np.testing.assert_allclose(scenario.path(0.0)[0], scenario.robot.ee_pose(scenario.q0))


def test_a_first_waypoint_9_mm_off_is_an_error_that_says_so():
    start = stock_ur5().ee_pose(Q_HOME)
    off = (start + [0.009, 0.0, 0.0]).tolist()
    with pytest.raises(InvalidScenario, match=r"path.waypoints\[0\]: is 9 mm from the end-effector"
                                              r".*\"start\""):
        parse_scenario(scene_data(path__waypoints=[off, [0.45, 0.109, 0.30]]), base_dir=CONFIGS)
    near = (start + [0.0005, 0.0, 0.0]).tolist()
    parse_scenario(scene_data(path__waypoints=[near, [0.45, 0.109, 0.30]]), base_dir=CONFIGS)
    with pytest.raises(InvalidScenario, match=r"path.waypoints\[1\]: 'start': only the first"):
        parse_scenario(scene_data(path__waypoints=["start", "start"]), base_dir=CONFIGS)
    with pytest.raises(InvalidScenario, match=r"path.waypoints\[0\]: expected a point or 'start'"):
        parse_scenario(scene_data(path__waypoints=["begin", [0.45, 0.109, 0.30]]), base_dir=CONFIGS)


# -- 5. demo --config, and one-line errors with exit code 2 ----------------------------------------


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    from qpredund.cli import main
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("argv, expected", [
    (("demo", "--scenario", str(CONFIGS / "ur5_branch.toml"), "--robot", "ur5"),
     "qpredund demo: --robot: 'ur5' is not served by the default configuration"),
    (("demo", "--config", str(CONFIGS / "missing.toml")), f"qpredund demo: {CONFIGS / 'missing.toml'}: cannot read"),
    (("compare", "--scenario", "nope"), "qpredund compare: scenario: unknown built-in 'nope'"),
    (("solve", "--input", str(CONFIGS / "missing.jsonl")), "qpredund solve: "),
    (("client", "--robot", "ur5", "--info", "--connect", "tcp/127.0.0.1:1", "--timeout", "0.5"),
     "qpredund client: "),
])
def test_errors_are_one_line_with_exit_code_2(capsys, argv, expected):
    code, _, err = run_cli(capsys, *argv)
    assert code == 2
    assert err.startswith(expected) and err.count("\n") == 1 and "Traceback" not in err


def test_error_line_folds_a_multi_line_message():
    from qpredund.cli import error_line
    from qpredund.service.process import ServerStartError
    line = error_line("demo", ServerStartError("qpredund serve did not become ready\nlog 1\nlog 2"))
    assert line == "qpredund demo: qpredund serve did not become ready log 1 log 2"


def test_demo_serves_your_robot_with_config(tmp_path, capsys):
    data = scene_data(duration=0.1, path__times=[0.0, 0.1])
    data["path"]["waypoints"] = ["start", [0.486, 0.109, 0.43]]
    scene = tmp_path / "ur5_short.toml"
    scene.write_text(_toml(data).replace('path = "ur5.urdf"', f'path = "{UR5_URDF}"'))
    code, out, err = run_cli(capsys, "demo", "--config", str(CONFIGS / "serve_ur5.toml"),
                             "--robot", "ur5", "--scenario", str(scene), "--no-figures",
                             "--out", str(tmp_path / "out"))
    assert code == 0, err
    assert "on the served robot 'ur5' (6 DoF)" in out
    assert (tmp_path / "out" / "ur5_branch_closed-form.json").is_file()


def _toml(data: dict) -> str:
    """A small TOML writer for the scene tables used here (strings, numbers, lists, tables)."""
    import json

    def value(v):
        return json.dumps(v) if not isinstance(v, bool) else str(v).lower()

    lines, tables = [], []
    for key, v in data.items():
        if isinstance(v, dict):
            tables.append((key, v))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            tables.extend((f"[{key}]", entry) for entry in v)
        else:
            lines.append(f"{key} = {value(v)}")
    for key, table in tables:
        lines.append(f"[{key}]" if not key.startswith("[") else f"[{key}]")
        lines.extend(f"{k} = {value(v)}" for k, v in table.items())
    return "\n".join(lines) + "\n"


# -- 2. the client API -----------------------------------------------------------------------------


def test_messages_is_the_public_wire_module():
    from qpredund import messages
    from qpredund._generated.qpredund.v1 import controller_pb2 as pb
    assert messages.SolveRequest is pb.SolveRequest and messages.RobotInfo is pb.RobotInfo
    assert messages.METHOD_CLOSED_FORM == pb.METHOD_CLOSED_FORM
    assert messages.METHOD_NAMES["METHOD_CLOSED_FORM"] == "closed-form"
    from qpredund.result import Method
    assert {Method(v) for v in messages.METHOD_NAMES.values()} == set(Method)
    for script in (ROOT / "clients" / "python").glob("*.py"):
        assert "_generated" not in script.read_text(), script


@pytest.mark.parametrize("changes, message", [
    ({"q": [0.0, float("nan"), 0, 0, 0, 0]}, r"q\[1\]: invalid value nan"),
    ({"obstacles": "branch"}, r"obstacles: given without constraints"),
    ({"qdot_previous": [0.0] * 6}, r"qdot_previous: only the acceleration rows"),
    ({"constraints": {"colision": True}}, r"constraints.colision: unknown option"),
    ({"constraints": {"safety_distance": 0.5}}, r"constraints.safety_distance"),
    ({"constraints": {}, "qdot_previous": [0.0] * 5}, r"qdot_previous: has 5 values, expected 6"),
    ({"method": "eq21"}, r"method: unknown method 'eq21'"),
    ({"weights": {"forearm_link": -1.0}}, r"weights\['forearm_link'\]"),
    ({"qdot_min": [1.0] * 6, "qdot_max": [0.5] * 6}, r"qdot_min\[0\]: 1.0 rad/s is above"),
    ({"robot": "a/b"}, r"robot: 'a/b' is not a robot name"),
])
def test_model_request_validates_at_the_edge(changes, message):
    from qpredund.client import model_request
    from qpredund.errors import InvalidRequest
    from qpredund.geometry import Capsule
    branch = Capsule([0.22, -0.4, 0.42], [0.22, 0.5, 0.42], 0.015, id="branch")
    arguments = dict(robot="ur5", q=[0.0] * 6, ee_velocity=[0.0, 0.0, -0.05],
                     references={"forearm_link": [0.0, 0.0, 0.1]})
    if changes.get("obstacles") == "branch":
        changes = {**changes, "obstacles": [branch]}
    arguments.update(changes)
    with pytest.raises(InvalidRequest, match=message):
        model_request(**arguments)


def test_model_request_with_obstacles_and_constraints_solves_like_the_local_rows():
    from qpredund.client import model_request
    from qpredund.limits import ConstraintOptions
    from qpredund.service.config import Defaults, RobotEntry
    from qpredund.service.handlers import PoolCache, RequestHandler, ServedRobot

    scenario = load_scenario(CONFIGS / "ur5_branch.toml")
    served = ServedRobot.load(RobotEntry("ur5", dict(scenario.robot_spec), Defaults(),
                                         base_dir=CONFIGS))
    handler = RequestHandler({"ur5": served}, Defaults(), 4)
    q = np.array(scenario.q0)
    previous = np.full(6, 0.05)
    options = {"collision": True, "link_radius": 0.04, "influence_distance": 0.3,
               "qddot_max": 20.0}
    request = model_request("ur5", q, [0.0, 0.0, -0.1], obstacles=scenario.obstacles,
                            constraints=options, qdot_previous=previous)
    response, ok = handler.solve(request.SerializeToString(), served, PoolCache())
    assert ok, response.message
    local = constrained_problem(scenario, q, [0.0, 0.0, -0.1],
                                ConstraintOptions(**options).with_previous(previous),
                                references={})
    expected = Controller("qp").solve(local)
    assert expected.qdot is not None, expected.message
    np.testing.assert_allclose(response.qdot, expected.qdot, atol=1e-7)
    assert any(label.startswith("damper:") for label in local.inequality_labels)


def test_python_example_avoids_the_branch_with_the_collision_rows(capsys):
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "avoid_branch", ROOT / "clients" / "python" / "avoid_branch.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main(["--spawn"]) == 0
    out = capsys.readouterr().out
    free, constrained = out.splitlines()[:2]
    assert "TOUCHES the branch" in free and "clear of the branch" in constrained


def test_every_toml_example_of_docs_scenarios_loads(tmp_path):
    import re
    text = (ROOT / "docs" / "scenarios.md").read_text()
    blocks = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 3
    for index, block in enumerate(blocks):
        data = tomllib.loads(block)
        scenario = parse_scenario(data, base_dir=CONFIGS)
        np.testing.assert_allclose(scenario.path(0.0)[0], scenario.robot.ee_pose(scenario.q0))
    assert "docs/scenarios.md" in (ROOT / "README.md").read_text()


def test_no_process_notes_in_docstrings():
    import re
    for path in (ROOT / "qpredund").rglob("*.py"):
        if "_generated" in path.parts:
            continue
        text = path.read_text()
        assert not re.search(r"NOTE to the|Interface notes|agreed interface", text), path


# -- 7. names -----------------------------------------------------------------------------------------


def test_the_ee_frame_name_is_the_end_effector_everywhere():
    from qpredund.errors import InvalidProblem
    scenario = parse_scenario(scene_data(weights={"tool_tip": 0.1, "tool0": 3.0}), base_dir=CONFIGS)
    assert scenario.ee_weight == 3.0
    data = scene_data()
    data["references"] = {"source": "explicit",
                          "points": {"tool0": {"direction": [0, 0, 1], "magnitude": 0.1}}}
    with pytest.raises(InvalidScenario, match="'tool0' is the end-effector"):
        parse_scenario(data, base_dir=CONFIGS)
    with pytest.raises(InvalidProblem, match="'tool0' is the end-effector"):
        build_problem(scenario.robot, Q_HOME, {"tool0": [0, 0, 1]}, {}, [0, 0, 0])


def test_model_mode_names_the_ee_frame_as_the_end_effector():
    from qpredund.client import model_request
    from qpredund.service.config import Defaults, RobotEntry
    from qpredund.service.handlers import PoolCache, RequestHandler, ServedRobot
    served = ServedRobot.load(RobotEntry("ur5", {"kind": "urdf", "path": str(UR5_URDF),
                                                 "ee_frame": "tool0"}, Defaults()))
    handler = RequestHandler({"ur5": served}, Defaults(), 4)
    request = model_request("ur5", Q_HOME, [0, 0, 0], {"tool0": [0, 0, 0.1]})
    response, ok = handler.solve(request.SerializeToString(), served, PoolCache())
    assert not ok and "'tool0' is the end-effector" in response.message


def test_scene_runs_are_named_after_their_methods_with_the_old_names_as_aliases():
    from qpredund.experiments.scenes import scene_runs
    runs = scene_runs(load_scenario(CONFIGS / "ur5_branch.toml"))
    assert [r.name for r in runs] == ["closed-form", "qp+limits"] + ["qp+collision"] * 3
    assert [r.alias for r in runs] == ["eq21", "qp-limits"] + ["qp-constrained"] * 3
    assert {r.method.value for r in runs} <= {r.name.split("+")[0] for r in runs}


def test_client_docstring_names_the_real_argument():
    import inspect
    from qpredund.client import Client
    assert "zenoh_config_file" in inspect.signature(Client).parameters
    assert "zenoh_config_file:" in Client.__doc__ and "zenoh_config:" not in Client.__doc__


# -- 3. references along the links ----------------------------------------------------------------


def test_link_reference_is_at_the_closest_point_with_its_own_jacobian_and_the_radius_counted():
    from qpredund.geometry import Circle
    from qpredund.references import ReferenceLaw, link_references
    from qpredund.robots import PlanarArm
    robot = PlanarArm([1.0, 1.0, 1.0])
    q = np.array([0.0, np.pi / 2, 0.0])          # link 2 runs from (1, 0) to (1, 1)
    branch = Circle([1.3, 0.4], 0.1, id="branch")
    law = ReferenceLaw(d_influence=0.5, d_safe=0.05, v_max=0.2)
    refs = {r.segment: r for r in link_references(law, robot, q, [branch], link_radius=0.05)}
    names = [name for name, _, _ in robot.segments(q)]
    link2 = refs[names[1]]
    np.testing.assert_allclose(link2.point, [1.0, 0.4], atol=1e-12)   # the closest axis point
    assert link2.distance == pytest.approx(0.3 - 0.1 - 0.05)           # surface to surface
    expected_speed = 0.2 * law.speed_fraction(0.15)
    np.testing.assert_allclose(link2.velocity, [-expected_speed, 0.0], atol=1e-12)
    np.testing.assert_allclose(link2.jacobian,
                               robot.segment_point_jacobian(q, names[1], [1.0, 0.4]))
    # the Jacobian moves that very point: finite differences of the point fixed on link 2
    eps = 1e-7
    for j in range(3):
        dq = np.zeros(3)
        dq[j] = eps
        _, a, b = robot.segments(q + dq)[1]
        moved = a + 0.4 * (b - a)
        np.testing.assert_allclose((moved - link2.point) / eps, link2.jacobian[:, j], atol=1e-5)
    assert link2.name == f"link:{names[1]}"


def test_segments_no_joint_moves_get_no_link_reference():
    from qpredund.references import ReferenceLaw, link_references
    scenario = load_scenario(CONFIGS / "ur5_forearm_branch.toml")
    refs = link_references(ReferenceLaw(0.15, 0.03, 0.3), scenario.robot, scenario.q0,
                           scenario.obstacles, 0.04)
    segments = [name for name, _, _ in scenario.robot.segments(scenario.q0)]
    assert segments[0] == "base_link" and "base_link" not in {r.segment for r in refs}
    assert {"upper_arm_link", "forearm_link", "wrist_1_link"} <= {r.segment for r in refs}
    assert all(np.any(r.jacobian) for r in refs)


def test_references_along_links_keep_the_forearm_off_where_control_points_collide():
    from qpredund.simulation import simulate
    data = tomllib.loads((CONFIGS / "ur5_forearm_branch.toml").read_text())
    links = parse_scenario(data, base_dir=CONFIGS)
    data["references"]["along_links"] = False
    points = parse_scenario(data, base_dir=CONFIGS)
    at_points = simulate(points, "closed-form")
    along = simulate(links, "closed-form")
    assert at_points.collided and at_points.contacts[0].segment == "forearm_link"
    assert not along.collided and along.min_clearance() > 0.0
    assert along.max_ee_error < 1e-3 and along.all_ok
    # the QP agrees with Eq. (21) on the link terms too (no bound binds here), with every solver
    # (OSQP's ADMM alone stopped 0.12 rad/s off on the weakly weighted wrist_3; its iterates are
    # finished on their active set since issue 28)
    for solver in ("daqp", "proxsuite", "osqp"):
        qp = simulate(links, "qp", solver)
        assert qp.max_qdot_diff_vs_closed_form() < 1e-6, solver


def test_remote_runs_refuse_link_references():
    from qpredund.remote import simulate_remote
    with pytest.raises(InvalidScenario, match="along_links"):
        simulate_remote(None, "ur5", load_scenario(CONFIGS / "ur5_forearm_branch.toml"))


# -- 6. forward kinematics, posture, tool axis ------------------------------------------------------


def test_forward_kinematics_reply_matches_the_model():
    from qpredund import messages
    from qpredund.service.config import Defaults, RobotEntry
    from qpredund.service.handlers import ServedRobot, forward_kinematics
    scenario = load_scenario(CONFIGS / "ur5_branch.toml")
    served = ServedRobot.load(RobotEntry("ur5", dict(scenario.robot_spec), Defaults(),
                                         base_dir=CONFIGS))
    ok, body = forward_kinematics(messages.FkRequest(q=Q_HOME.tolist(), seq=7).SerializeToString(),
                                  served)
    assert ok
    reply = messages.FkResponse.FromString(body)
    assert reply.seq == 7 and [p.name for p in reply.points] == list(served.robot.control_points)
    positions = served.robot.point_positions(Q_HOME)
    for point in reply.points:
        np.testing.assert_allclose(point.position, positions[point.name])
    segments = served.robot.segments(Q_HOME)
    assert [s.name for s in reply.segments] == [name for name, _, _ in segments]
    for message, (_, start, end) in zip(reply.segments, segments):
        np.testing.assert_allclose(message.start, start)
        np.testing.assert_allclose(message.end, end)
    np.testing.assert_allclose(reply.ee_pose, served.robot.ee_pose(Q_HOME))
    ok, body = forward_kinematics(messages.FkRequest(q=[0.0] * 5).SerializeToString(), served)
    error = messages.SolveResponse.FromString(body)
    assert not ok and error.status == messages.STATUS_INVALID_REQUEST and "q" in error.message


def test_forward_kinematics_over_zenoh():
    from qpredund.client import Client, ServiceError
    from qpredund.service.process import start_server
    server = start_server("--workers", "1")
    try:
        with Client(connect=[server.endpoint], timeout=5.0) as client:
            reply = client.fk("planar3", [np.pi, -np.pi / 2, 0.0], seq=3)
            by_name = {p.name: list(p.position) for p in reply.points}
            np.testing.assert_allclose(by_name["ee"], [-1.0, 2.0], atol=1e-12)
            assert reply.seq == 3 and len(reply.segments) == 3
            with pytest.raises(ServiceError, match="q"):
                client.fk("planar3", [0.0, 0.0])
            with pytest.raises(ServiceError, match="unknown robot"):
                client.fk("ur5", [0.0] * 6)
    finally:
        assert server.stop() == 0


def test_posture_term_keeps_the_free_wrist_near_its_nominal_angle():
    from qpredund.posture import posture_term
    from qpredund.simulation import simulate
    term = posture_term([0.1, -0.2], [0.0, 0.0], weight=0.01, gain=2.0)
    np.testing.assert_allclose(term.jacobian, np.eye(2))
    np.testing.assert_allclose(term.velocity, [-0.2, 0.4])
    data = scene_data()
    free = simulate(parse_scenario(data, base_dir=CONFIGS), "closed-form")
    data["posture"] = {"q_nominal": "start", "weight": 0.01, "gain": 1.0}
    held = simulate(parse_scenario(data, base_dir=CONFIGS), "closed-form")
    drift = lambda trace: np.abs(trace.q - trace.q[0]).max(axis=0)  # noqa: E731
    assert drift(free)[5] > 0.5 and drift(held)[5] < 0.05      # wrist_3 wanders without it
    assert held.max_ee_error < 1e-3 and held.all_ok
    # with a posture even the stock frames give a positive definite Sigma1^
    stock = stock_scene(posture={"q_nominal": "start"})
    assert simulate(stock, "closed-form").all_ok


def test_posture_in_model_mode_equals_the_local_term():
    from qpredund.client import model_request
    from qpredund.errors import InvalidRequest
    from qpredund.posture import Posture
    from qpredund.service.config import Defaults, RobotEntry
    from qpredund.service.handlers import PoolCache, RequestHandler, ServedRobot
    scenario = parse_scenario(scene_data(posture={"q_nominal": "start", "gain": 0.0}),
                              base_dir=CONFIGS)
    served = ServedRobot.load(RobotEntry("ur5", dict(scenario.robot_spec), Defaults(),
                                         base_dir=CONFIGS))
    handler = RequestHandler({"ur5": served}, Defaults(), 4)
    q = np.array(scenario.q0) + 0.05
    request = model_request("ur5", q, [0.0, 0.0, -0.05], posture=scenario.posture,
                            qdot_min=-scenario.velocity_limit, qdot_max=scenario.velocity_limit)
    assert request.posture.HasField("gain") and request.posture.gain == 0.0
    response, ok = handler.solve(request.SerializeToString(), served, PoolCache())
    assert ok, response.message
    local = scenario.build_problem(q, [0.0, 0.0, -0.05], references={})
    local_posture = Posture(scenario.q0, 0.01, 0.0).term(q)
    from dataclasses import replace
    expected = Controller("qp").solve(replace(local, terms=(local_posture,)))
    np.testing.assert_allclose(response.qdot, expected.qdot, atol=1e-7)
    with pytest.raises(InvalidRequest, match="posture.q_nominal: has 2 values"):
        model_request("ur5", q, [0.0, 0.0, 0.0], posture={"q_nominal": [0.0, 0.0]})


def test_tool_axis_task_constrains_the_axis_direction_and_leaves_the_roll_free():
    robot = PinocchioArm(UR5_URDF, ee_frame="tool0", control_frames=STOCK_FRAMES + ("tool_tip",),
                         ee_task="axis-z")
    pose = PinocchioArm(UR5_URDF, ee_frame="tool0", ee_task="pose")
    q = Q_HOME + 0.1
    jacobian = robot.ee_jacobian(q)
    assert jacobian.shape == (5, 6) and robot.ee_task_size == 5
    p, axis = robot.ee_pose(q)[:3], robot.ee_pose(q)[3:]
    np.testing.assert_allclose(np.linalg.norm(axis), 1.0)
    # finite differences: the first rows move p, the last two are the tilt rates of the axis
    full = pose.ee_jacobian(q)
    np.testing.assert_allclose(jacobian[:3], full[:3], atol=1e-12)
    eps = 1e-7
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = eps
        moved = robot.ee_pose(q + dq)
        np.testing.assert_allclose((moved[:3] - p) / eps, jacobian[:3, j], atol=1e-5)
        axis_rate = (moved[3:] - axis) / eps
        omega = full[3:, j]
        np.testing.assert_allclose(axis_rate, np.cross(omega, axis), atol=1e-5)
    # the roll about the tool axis is in the task's null space: a pure roll leaves every row at 0
    rotation_rows = np.vstack([jacobian[3:], axis @ full[3:]])
    assert np.linalg.matrix_rank(rotation_rows, tol=1e-9) == 3
    # a solve that tilts the axis towards a target turns it that way while moving the tool
    target = np.array([0.3, 0.0, -1.0])
    xd = robot.axis_task_velocity(q, [0.0, 0.0, -0.05], target, gain=1.0)
    problem = build_problem(robot, q, {}, {}, xd)
    qdot = Controller("qp").solve(problem).qdot
    after = robot.ee_pose(q + 0.01 * qdot)
    before_angle = np.arccos(np.clip(axis @ target / np.linalg.norm(target), -1, 1))
    after_angle = np.arccos(np.clip(after[3:] @ target / np.linalg.norm(target), -1, 1))
    assert after_angle < before_angle
    np.testing.assert_allclose((after[:3] - p) / 0.01, [0.0, 0.0, -0.05], atol=1e-3)


def test_segments_are_named_after_the_link_they_lie_in_with_the_old_name_as_alias():
    robot = stock_ur5()
    names = [name for name, _, _ in robot.segments(Q_HOME)]
    assert names == ["base_link", "shoulder_link", "upper_arm_link", "forearm_link",
                     "wrist_1_link", "wrist_2_link", "wrist_3_link"]
    positions = {name: (start, end) for name, start, end in robot.segments(Q_HOME)}
    import pinocchio as pin
    model = robot._model
    data = model.createData()
    pin.framesForwardKinematics(model, data, Q_HOME)
    joint = {name: data.oMi[model.getJointId(name)].translation for name in robot.joint_names}
    np.testing.assert_allclose(positions["forearm_link"][0], joint["elbow_joint"], atol=1e-12)
    np.testing.assert_allclose(positions["forearm_link"][1], joint["wrist_1_joint"], atol=1e-12)
    np.testing.assert_allclose(positions["base_link"][1], joint["shoulder_pan_joint"], atol=1e-12)
    np.testing.assert_array_equal(robot.segment_point_jacobian(Q_HOME, "world", [0, 0, 0.05]),
                                  robot.segment_point_jacobian(Q_HOME, "base_link", [0, 0, 0.05]))


def test_compare_warns_about_unseen_joints_before_running(tmp_path, capsys):
    data = scene_data(duration=0.05, path__times=[0.0, 0.05],
                      robot__control_frames=list(STOCK_FRAMES))
    data["path"]["waypoints"] = ["start", [0.487, 0.109, 0.43]]
    data.pop("weights")
    scene = tmp_path / "stock.toml"
    scene.write_text(_toml(data).replace('path = "ur5.urdf"', f'path = "{UR5_URDF}"'))
    code, out, err = run_cli(capsys, "compare", "--scenario", str(scene))
    assert code == 0
    assert "warning" in err and "wrist_3_joint" in err and "control point off" in err
    assert "held still" in out
