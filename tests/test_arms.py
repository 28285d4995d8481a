"""Real arms: example-robot-data by name, continuous and locked joints, frames from the configuration.

The arms of example-robot-data need the optional extra ``qpredund[robots]`` (``make test`` installs
it); without it those tests are skipped, the others run on the bundled URDFs.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from service_fixtures import start_server

from qpredund import Controller, Problem, Term, solve
from qpredund.client import Client, model_request
from qpredund.errors import InvalidScenario
from qpredund.robots import ARMS, PANDA_URDF, FrameSpec, PinocchioArm, load_robot
from qpredund.robots.model_build import configuration
from qpredund.step import build_problem

try:
    import example_robot_data
except ImportError:  # the optional extra qpredund[robots] is not installed
    example_robot_data = None

CONFIGS = Path(__file__).resolve().parent.parent / "configs"
needs_package = pytest.mark.skipif(example_robot_data is None,
                                   reason="needs the extra qpredund[robots] (example-robot-data)")

#: Central-difference step (rad or m) and tolerance (m/rad) of the Jacobian checks.
STEP = 1e-6
FD_TOLERANCE = 1e-7
#: Postures drawn per arm (fixed seed): angles of unbounded joints within [-pi, pi].
POSTURES = 5


#: The Panda's "ready" posture, rad.
READY = (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785)


def sample_postures(arm: PinocchioArm, count: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    low = np.where(np.isfinite(arm.q_min), arm.q_min, -np.pi)
    high = np.where(np.isfinite(arm.q_max), arm.q_max, np.pi)
    return [rng.uniform(low, high) for _ in range(count)]


@pytest.fixture(scope="module", autouse=True)
def load_each_package_arm_once():
    """The package's loader reads meshes (1-3 s an arm): load each arm once for this module."""
    from functools import lru_cache

    from qpredund.robots import catalog

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(catalog, "load_package_arm", lru_cache(maxsize=None)(catalog.load_package_arm))
        yield


@pytest.fixture(scope="module", params=[pytest.param(name, marks=needs_package)
                                        for name in sorted(ARMS)])
def arm(request) -> PinocchioArm:
    return load_robot({"kind": "example-robot-data", "model": request.param})


def finite_difference(function, q: np.ndarray) -> np.ndarray:
    columns = []
    for j in range(q.size):
        step = np.zeros(q.size)
        step[j] = STEP
        columns.append((function(q + step) - function(q - step)) / (2 * STEP))
    return np.stack(columns, axis=-1)


def test_every_supported_arm_has_jacobians_equal_to_finite_differences(arm: PinocchioArm) -> None:
    for q in sample_postures(arm, POSTURES):
        jacobians = arm.point_jacobians(q)
        for point in arm.control_points:
            numeric = finite_difference(lambda x: arm.point_positions(x)[point], q)
            np.testing.assert_allclose(jacobians[point], numeric, atol=FD_TOLERANCE,
                                       err_msg=f"{arm.name}: {point}")
        numeric_ee = finite_difference(lambda x: arm.ee_pose(x), q)
        np.testing.assert_allclose(arm.ee_jacobian(q), numeric_ee, atol=FD_TOLERANCE)
        for name, start, end in arm.segments(q):
            x = 0.3 * start + 0.7 * end
            fixed = _body_point(arm, q, name, x)
            numeric_x = finite_difference(fixed, q)
            np.testing.assert_allclose(arm.segment_point_jacobian(q, name, x), numeric_x,
                                       atol=FD_TOLERANCE, err_msg=f"{arm.name}: segment {name}")


def _body_point(arm: PinocchioArm, q0: np.ndarray, segment: str, x: np.ndarray):
    """World position, as a function of q, of the point that is at ``x`` at ``q0`` on the segment's
    body (independent of the arm's own Jacobian code: placements only)."""
    model = arm.model
    data = model.createData()
    joint = _segment_joint(arm, segment)

    def placement(q: np.ndarray) -> pin.SE3:
        pin.forwardKinematics(model, data, configuration(model, q))
        return data.oMi[joint].copy()

    local = placement(q0).actInv(x)
    return lambda q: placement(q).act(local)


def _segment_joint(arm: PinocchioArm, segment: str) -> int:
    return {s.name: s.start_joint for s in arm._segments}[segment]


def test_default_control_frames_see_every_joint(arm: PinocchioArm) -> None:
    """Sigma1^ = sum_i 2 k_i J_i' J_i + 2 k_n J_n' J_n (k = 1, every default point) is positive definite."""
    for q in sample_postures(arm, 20, seed=1):
        sigma = sum(2.0 * jacobian.T @ jacobian for jacobian in arm.point_jacobians(q).values())
        assert np.linalg.eigvalsh(sigma)[0] > 1e-6, f"{arm.name} at {q}"


def test_default_ee_and_control_points_follow_the_table(arm: PinocchioArm) -> None:
    defaults = ARMS[arm.name]
    assert arm.ee_frame == defaults.ee_frame
    assert arm.control_points == defaults.control_frames + ("ee",)
    assert set(arm.locked_joints) == set(defaults.locked_joints)


def test_model_mode_solve_equals_raw_mode_with_independent_jacobians(arm: PinocchioArm) -> None:
    """The problem built from the arm equals one built from RobotWrapper-free Pinocchio Jacobians
    of the package's own (unreduced) URDF model at the same posture, and both solve alike."""
    q = sample_postures(arm, 1, seed=2)[0]
    points = [p for p in arm.control_points if p != "ee"][:3]
    references = {p: np.array([0.05, -0.02, 0.03]) * (k + 1) for k, p in enumerate(points)}
    weights = {p: 1.0 + k for k, p in enumerate(points)}
    ee_velocity = np.array([0.02, 0.0, -0.01])
    model_problem = build_problem(arm, q, references, weights, ee_velocity)
    independent = _independent_jacobians(arm, q, points + [arm.ee_frame])
    raw = Problem(terms=tuple(Term(jacobian=independent[p], velocity=references[p], weight=weights[p],
                                   point=p) for p in points),
                  ee_jacobian=independent[arm.ee_frame], ee_velocity=ee_velocity,
                  qdot_min=-arm.qdot_max, qdot_max=arm.qdot_max)
    for term, raw_term in zip(model_problem.terms, raw.terms):
        np.testing.assert_allclose(term.jacobian, raw_term.jacobian, atol=1e-12)
    np.testing.assert_allclose(model_problem.ee_jacobian, raw.ee_jacobian, atol=1e-12)
    np.testing.assert_allclose(solve(model_problem).qdot, solve(raw).qdot, atol=1e-9)


def _independent_jacobians(arm: PinocchioArm, q: np.ndarray, frames: list[str]) -> dict:
    """Jacobians from the full model of the package's URDF (no locking, frames added by hand),
    the locked joints held at their positions and their columns dropped."""
    from qpredund.robots import catalog

    model = pin.Model(catalog.load_package_arm(arm.name).model)   # the package's unreduced model
    defaults = ARMS[arm.name]
    for spec in defaults.frames:
        parent = model.getFrameId(spec.parent)
        offset = pin.SE3(pin.rpy.rpyToMatrix(*spec.rpy), np.array(spec.xyz))
        model.addFrame(pin.Frame(spec.name, model.frames[parent].parentJoint, parent,
                                 model.frames[parent].placement * offset, pin.FrameType.OP_FRAME))
    data = model.createData()
    config = pin.neutral(model)
    active_columns = []
    angles = iter(q)
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        name = model.names[joint_id]
        value = arm.locked_joints[name] if name in arm.locked_joints else next(angles)
        if name not in arm.locked_joints:
            active_columns.append(joint.idx_v)
        if joint.nq == 2:
            config[joint.idx_q:joint.idx_q + 2] = [np.cos(value), np.sin(value)]
        else:
            config[joint.idx_q] = value
    pin.computeJointJacobians(model, data, config)
    pin.updateFramePlacements(model, data)
    return {frame: pin.getFrameJacobian(model, data, model.getFrameId(frame),
                                        pin.LOCAL_WORLD_ALIGNED)[:3, active_columns]
            for frame in frames}


@needs_package
def test_kinova_continuous_joints_take_one_angle_and_have_no_position_limits() -> None:
    kinova = load_robot({"kind": "example-robot-data", "model": "kinova"})
    assert kinova.dof == 6 and kinova.model.nq == 9
    assert kinova.continuous_joints == (True, False, False, True, False, True)
    continuous = np.array(kinova.continuous_joints)
    assert np.all(np.isinf(kinova.q_min[continuous])) and np.all(np.isinf(kinova.q_max[continuous]))
    assert np.all(np.isfinite(kinova.q_min[~continuous]))
    q = sample_postures(kinova, 1)[0]
    turned = q.copy()
    turned[continuous] += 2 * np.pi   # a full turn of every continuous joint: the same posture
    np.testing.assert_allclose(kinova.ee_pose(turned), kinova.ee_pose(q), atol=1e-12)
    config = kinova.configuration(q)
    assert config.shape == (9,)
    np.testing.assert_allclose(config[:2], [np.cos(q[0]), np.sin(q[0])])


@needs_package
def test_panda_fingers_lock_by_default_and_unlock_on_request() -> None:
    locked = load_robot({"kind": "example-robot-data", "model": "panda"})
    assert locked.dof == 7 and locked.joint_names == tuple(f"panda_joint{j}" for j in range(1, 8))
    assert locked.locked_joints == {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}
    full = load_robot({"kind": "example-robot-data", "model": "panda", "locked_joints": {}})
    assert full.dof == 9 and "panda_finger_joint1" in full.joint_names
    half = load_robot({"kind": "example-robot-data", "model": "panda",
                       "locked_joints": {"panda_finger_joint1": 0.01, "panda_finger_joint2": 0.01}})
    q = np.array(READY)
    # the tcp does not depend on the opening; the fingertip frames hang on the hand, not the fingers
    np.testing.assert_allclose(half.ee_pose(q), locked.ee_pose(q), atol=1e-12)
    np.testing.assert_allclose(full.ee_pose(np.concatenate([q, [0.01, 0.01]])), locked.ee_pose(q),
                               atol=1e-12)


@needs_package
def test_the_package_panda_matches_the_bundled_panda_kinematics() -> None:
    """The vendor URDF (fingers locked) and the bundled kinematic copy agree on every shared point."""
    vendor = load_robot({"kind": "example-robot-data", "model": "panda"})
    bundled = load_robot({"kind": "panda"})
    assert vendor.control_points == bundled.control_points
    for q in sample_postures(bundled, 3):
        vendor_points, bundled_points = vendor.point_positions(q), bundled.point_positions(q)
        for point in bundled.control_points:
            np.testing.assert_allclose(vendor_points[point], bundled_points[point], atol=1e-6)
        np.testing.assert_allclose(vendor.qdot_max, bundled.qdot_max, rtol=1e-3)


@needs_package
def test_locked_joint_errors_name_the_joint() -> None:
    base = {"kind": "example-robot-data", "model": "panda"}
    for locked, message in (({"panda_finger_joint9": 0.0}, "unknown joint 'panda_finger_joint9'"),
                            ({"panda_finger_joint1": 0.5}, r"panda_finger_joint1: 0.5 is outside"),
                            ({"panda_finger_joint1": "open"}, "expected a finite number"),
                            ({f"panda_joint{j}": v for j, v in enumerate(READY, start=1)}
                             | {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0},
                             "every joint is locked")):
        with pytest.raises(InvalidScenario, match=message):
            load_robot(base | {"locked_joints": locked})
    with pytest.raises(InvalidScenario, match="unsupported arm 'ur42'.*supported: ur5"):
        load_robot({"kind": "example-robot-data", "model": "ur42"})


@needs_package
def test_frames_from_the_configuration_serve_as_ee_and_control_points() -> None:
    tcp = {"name": "tcp", "parent": "link_eef", "xyz": [0.0, 0.0, 0.12], "rpy": [0.0, 0.0, 0.0]}
    side = {"name": "jaw", "parent": "tcp", "xyz": [0.03, 0.0, 0.0], "rpy": [0.0, 0.0, np.pi / 2]}
    xarm = load_robot({"kind": "example-robot-data", "model": "xarm7", "frames": [tcp, side],
                       "ee_frame": "tcp", "ee_task": "pose", "control_frames": ["link4", "jaw"]})
    reference = load_robot({"kind": "example-robot-data", "model": "xarm7"})
    q = sample_postures(xarm, 1)[0]
    placement = reference.model.createData()
    pin.framesForwardKinematics(reference.model, placement, q)
    eef = placement.oMf[reference.model.getFrameId("link_eef")]
    np.testing.assert_allclose(xarm.ee_pose(q)[:3], eef.act(np.array([0.0, 0.0, 0.12])), atol=1e-12)
    np.testing.assert_allclose(xarm.point_positions(q)["jaw"], eef.act(np.array([0.03, 0.0, 0.12])),
                               atol=1e-12)
    assert xarm.control_points == ("link4", "jaw", "ee")


@needs_package
@pytest.mark.parametrize("frames, message", [
    ([{"name": "tcp", "parent": "nowhere"}], r"frames.tcp.parent: unknown frame 'nowhere'"),
    ([{"name": "link4", "parent": "link_eef"}], "already has a frame 'link4'"),
    ([{"name": "tcp", "parent": "link_eef", "xyz": [0, 0]}], r"frames\[0\].xyz: expected 3"),
    ([{"name": "tcp", "parent": "link_eef", "rpy": [0, 0, float("nan")]}], "rpy: expected 3 finite"),
    ([{"name": "tcp", "parent": "link_eef", "offset": 1}], "frames\\[0\\].offset: unknown key"),
    ({"name": "tcp"}, "expected an array of tables"),
])
def test_frame_errors_name_the_frame_and_key(frames, message) -> None:
    with pytest.raises(InvalidScenario, match=message):
        load_robot({"kind": "example-robot-data", "model": "xarm7", "frames": frames})


def test_bundled_panda_defaults_see_joint_7_and_a_user_frame_replaces_a_default() -> None:
    panda = load_robot({"kind": "panda"})
    q = np.array(READY)
    sigma = sum(j.T @ j for j in panda.point_jacobians(q).values())
    assert np.linalg.eigvalsh(sigma)[0] > 1e-6
    moved = load_robot({"kind": "panda", "frames": [
        {"name": "panda_leftfinger_tip", "parent": "panda_hand", "xyz": [0.0, 0.02, 0.1034]}]})
    gap = moved.point_positions(q)["panda_leftfinger_tip"] - moved.point_positions(q)["ee"]
    np.testing.assert_allclose(np.linalg.norm(gap), 0.02, atol=1e-12)


def test_continuous_joint_from_a_plain_urdf(tmp_path: Path) -> None:
    urdf = tmp_path / "wheel.urdf"
    urdf.write_text(
        '<robot name="wheel"><link name="a"/><link name="b"/><link name="c"/>'
        '<joint name="spin" type="continuous"><parent link="a"/><child link="b"/>'
        '<axis xyz="0 0 1"/><limit effort="1" velocity="2.0"/></joint>'
        '<joint name="arm" type="fixed"><parent link="b"/><child link="c"/>'
        '<origin xyz="0.5 0 0"/></joint></robot>')
    wheel = PinocchioArm(urdf, ee_frame="c")
    assert wheel.dof == 1 and wheel.continuous_joints == (True,)
    np.testing.assert_allclose(wheel.ee_pose([np.pi / 2]), [0.0, 0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(wheel.ee_pose([5 * np.pi / 2]), [0.0, 0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(wheel.ee_jacobian([0.0]), [[0.0], [0.5], [0.0]], atol=1e-12)


@needs_package
def test_a_frame_may_hang_on_a_locked_joint() -> None:
    """Frames are added before joints are locked: a tip on a finger follows the locked opening."""
    spec = {"kind": "example-robot-data", "model": "panda",
            "frames": [{"name": "pad", "parent": "panda_leftfinger", "xyz": [0.0, 0.0, 0.045]}],
            "control_frames": ["pad"]}
    narrow = load_robot(spec | {"locked_joints": {"panda_finger_joint1": 0.0,
                                                  "panda_finger_joint2": 0.0}})
    wide = load_robot(spec | {"locked_joints": {"panda_finger_joint1": 0.04,
                                                "panda_finger_joint2": 0.04}})
    q = np.zeros(7)
    q[3], q[5] = -1.5, 1.5
    distance = np.linalg.norm(wide.point_positions(q)["pad"] - narrow.point_positions(q)["pad"])
    np.testing.assert_allclose(distance, 0.04, atol=1e-12)


def test_frame_spec_reads_defaults() -> None:
    spec = FrameSpec.from_mapping({"name": "tcp", "parent": "panda_hand"}, "robot.frames[0]")
    assert spec == FrameSpec("tcp", "panda_hand", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert PANDA_URDF.is_file()


@needs_package
def test_served_arms_send_continuous_and_locked_joints_and_solve_like_local(tmp_path: Path) -> None:
    """Through ``qpredund serve`` and the Python client: RobotInfo of the Jaco 2 (continuous joints)
    and of configs/panda_tool.toml (locked fingers, tool frame), and model-mode solves equal to
    local solves of the same robots (a continuous angle beyond 2 pi is accepted as is)."""
    text = (CONFIGS / "panda_tool.toml").read_text()
    config = tmp_path / "serve.toml"   # the panda of configs/panda_tool.toml and a Jaco 2
    config.write_text('[[robots]]\nname = "jaco"\nkind = "example-robot-data"\nmodel = "kinova"\n\n'
                      + text[text.index("[[robots]]"):])
    kinova = load_robot({"kind": "example-robot-data", "model": "kinova", "name": "jaco"})
    panda = load_robot(tomllib.loads(text)["robots"][0])
    with start_server("--workers", "1", config=config) as server:
        with Client(connect=[server.endpoint], timeout=10.0) as client:
            jaco = client.info("jaco")
            assert list(jaco.continuous) == [True, False, False, True, False, True]
            assert jaco.q_min[0] == -np.inf and jaco.q_max[5] == np.inf
            assert list(jaco.segments) == list(kinova.segment_names)
            tool = client.info("panda")
            assert tool.dof == 7 and "panda_finger_joint1" not in tool.joint_names
            assert {(j.name, j.position) for j in tool.locked_joints} == {
                ("panda_finger_joint1", 0.02), ("panda_finger_joint2", 0.02)}
            for served, robot, q, refs in (
                    ("jaco", kinova, [7.0, 2.6, 1.2, -8.0, 1.0, 0.5],
                     {"j2s6s200_link_finger_tip_1": [0.02, 0.0, 0.01]}),
                    ("panda", panda, list(READY), {"panda_leftfinger_tip": [0.0, 0.03, 0.0]})):
                response = client.solve(model_request(served, q, [0.02, 0.0, -0.01], refs))
                expected = Controller().solve(build_problem(robot, q, refs, {}, [0.02, 0.0, -0.01]))
                np.testing.assert_allclose(response.qdot, expected.qdot, atol=1e-7)


def test_a_served_scenario_config_keeps_its_robot_frames() -> None:
    """serve_config_text writes the scenario's [[robot.frames]] as inline tables that parse back."""
    from qpredund.remote import serve_config_text
    from qpredund.scenario import load_scenario

    harvest = load_scenario("harvest_panda")
    table = tomllib.loads(serve_config_text({"panda": harvest}))["robots"][0]
    assert table["frames"] == harvest.robot_spec["frames"]
    assert table["kind"] == "panda" and table["control_frames"][-1] == "panda_rightfinger_tip"
