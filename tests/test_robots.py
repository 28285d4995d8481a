"""Robot kinematics: Jacobians against finite differences, planar arm against Pinocchio, loaders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from qpredund.errors import InvalidProblem, InvalidScenario
from qpredund.robots import PANDA_URDF, PinocchioArm, PlanarArm, Robot, load_robot, panda_arm
from qpredund.step import build_problem

PLANAR3_URDF = Path(__file__).resolve().parents[1] / "qpredund" / "robots" / "data" / "planar3.urdf"
STEP = 1e-6  # central-difference step, rad
THETA0 = np.array([np.pi, -np.pi / 2, 0.0])


def random_q(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    lower = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    upper = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    return rng.uniform(lower, upper)


def central_difference(function, q: np.ndarray) -> np.ndarray:
    """d function / dq (rows of function's output x dof) by central differences."""
    columns = []
    for j in range(q.size):
        step = np.zeros_like(q)
        step[j] = STEP
        columns.append((function(q + step) - function(q - step)) / (2 * STEP))
    return np.stack(columns, axis=1)


def rotation_difference(robot: PinocchioArm, q: np.ndarray) -> np.ndarray:
    """Angular-velocity Jacobian (3 x dof, world axes) of the ee frame by central differences."""
    def rotation(qq: np.ndarray) -> np.ndarray:
        return pin.exp3(robot.ee_pose(qq)[3:])
    columns = []
    for j in range(q.size):
        step = np.zeros_like(q)
        step[j] = STEP
        delta = rotation(q + step) @ rotation(q - step).T  # world-axes rotation over 2 STEP
        columns.append(pin.log3(delta) / (2 * STEP))
    return np.stack(columns, axis=1)


@pytest.fixture(scope="module")
def panda() -> PinocchioArm:
    return panda_arm()


@pytest.fixture(scope="module")
def planar3_pinocchio() -> PinocchioArm:
    return PinocchioArm(PLANAR3_URDF, ee_frame="link3_end", control_frames=["link1_end", "link2_end"])


# -- planar arm -------------------------------------------------------------------------------------

def test_theta0_puts_the_paper_arm_end_effector_at_minus_one_two() -> None:
    arm = PlanarArm([1, 1, 1])
    np.testing.assert_allclose(arm.ee_pose(THETA0), [-1.0, 2.0], atol=1e-12)
    positions = arm.point_positions(THETA0)
    np.testing.assert_allclose(positions["link1"], [-1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(positions["link2"], [-1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(positions["link3"], positions["ee"])
    assert arm.control_points == ("link1", "link2", "link3", "ee")
    assert (arm.dof, arm.ee_task_size, arm.workspace_dim, arm.ee_point) == (3, 2, 2, "ee")
    assert isinstance(arm, Robot)


def test_planar_default_limits_contain_theta0() -> None:
    arm = PlanarArm([1, 1, 1])
    assert np.all(arm.q_min < THETA0) and np.all(THETA0 < arm.q_max)
    np.testing.assert_array_equal(arm.qdot_max, [1.0, 1.0, 1.0])
    custom = PlanarArm([1, 2], q_min=-1, q_max=[1, 2], qdot_max=0.5)
    np.testing.assert_array_equal(custom.q_min, [-1, -1])
    np.testing.assert_array_equal(custom.q_max, [1, 2])
    np.testing.assert_array_equal(custom.qdot_max, [0.5, 0.5])


@pytest.mark.parametrize("lengths", [[1.0], [1.0, 1.0, 1.0], [0.3, 1.2, 0.7, 0.5, 0.9]])
def test_planar_jacobians_match_finite_differences(lengths: list[float]) -> None:
    arm = PlanarArm(lengths)
    rng = np.random.default_rng(len(lengths))
    for _ in range(5):
        q = random_q(arm, rng)
        jacobians = arm.point_jacobians(q)
        for point in arm.control_points:
            expected = central_difference(lambda qq: arm.point_positions(qq)[point], q)
            np.testing.assert_allclose(jacobians[point], expected, atol=1e-7)
        np.testing.assert_allclose(arm.ee_jacobian(q), jacobians["ee"])


def test_planar_link_jacobians_have_zero_trailing_columns() -> None:
    jacobians = PlanarArm([1, 1, 1]).point_jacobians(THETA0)
    np.testing.assert_array_equal(jacobians["link1"][:, 1:], 0.0)
    np.testing.assert_array_equal(jacobians["link2"][:, 2:], 0.0)


def test_planar_segment_point_jacobian_matches_finite_differences() -> None:
    arm = PlanarArm([0.8, 1.1, 0.6])
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = random_q(arm, rng)
        for name, start, end in arm.segments(q):
            along, across = rng.uniform(-0.5, 1.5, size=2)  # off the segment too: any attached point
            point = start + along * (end - start) + across * np.array([-1, 1]) * (end - start)[::-1]

            def moved(qq: np.ndarray, name: str = name) -> np.ndarray:
                _, s, e = next(seg for seg in arm.segments(qq) if seg[0] == name)
                return s + along * (e - s) + across * np.array([-1, 1]) * (e - s)[::-1]

            np.testing.assert_allclose(arm.segment_point_jacobian(q, name, point),
                                       central_difference(moved, q), atol=1e-7)


def test_planar_matches_pinocchio_on_the_equivalent_urdf(planar3_pinocchio: PinocchioArm) -> None:
    arm = PlanarArm([1, 1, 1])
    urdf = planar3_pinocchio
    np.testing.assert_allclose(urdf.q_min, arm.q_min)
    np.testing.assert_allclose(urdf.q_max, arm.q_max)
    np.testing.assert_allclose(urdf.qdot_max, arm.qdot_max)
    rng = np.random.default_rng(3)
    for q in [THETA0] + [random_q(arm, rng) for _ in range(5)]:
        planar_j = arm.point_jacobians(q)
        urdf_j = urdf.point_jacobians(q)
        urdf_p = urdf.point_positions(q)
        for planar_name, urdf_name in (("link1", "link1_end"), ("link2", "link2_end"), ("ee", "ee")):
            np.testing.assert_allclose(urdf_j[urdf_name][:2], planar_j[planar_name], atol=1e-12)
            np.testing.assert_allclose(urdf_j[urdf_name][2], 0.0, atol=1e-12)
            np.testing.assert_allclose(urdf_p[urdf_name][:2], arm.point_positions(q)[planar_name],
                                       atol=1e-12)
        for (p_name, p_start, p_end), (u_name, u_start, u_end) in zip(arm.segments(q),
                                                                      urdf.segments(q), strict=True):
            assert p_name == u_name
            np.testing.assert_allclose(u_start[:2], p_start, atol=1e-12)
            np.testing.assert_allclose(u_end[:2], p_end, atol=1e-12)
            point = 0.3 * p_start + 0.7 * p_end + np.array([0.2, -0.1])
            np.testing.assert_allclose(
                urdf.segment_point_jacobian(q, u_name, np.append(point, 0.0))[:2],
                arm.segment_point_jacobian(q, p_name, point), atol=1e-12)


# -- Pinocchio arm ----------------------------------------------------------------------------------

def test_panda_has_the_published_limits_and_frames(panda: PinocchioArm) -> None:
    assert (panda.dof, panda.ee_task_size, panda.workspace_dim) == (7, 3, 3)
    assert panda.joint_names == tuple(f"panda_joint{k}" for k in range(1, 8))
    np.testing.assert_allclose(panda.qdot_max, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(panda.q_min, [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175,
                                             -2.8973])
    np.testing.assert_allclose(panda.q_max, [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
    assert panda.control_points[-1] == "ee" and "panda_link4" in panda.control_points
    assert isinstance(panda, Robot)
    # At q = 0 the arm stands up: flange at 0.333 + 0.316 + 0.384 - 0.107 m, 0.088 m forward.
    positions = panda.point_positions(np.zeros(7))
    np.testing.assert_allclose(positions["panda_link8"], [0.088, 0.0, 0.926], atol=1e-12)
    np.testing.assert_allclose(positions["ee"], [0.088, 0.0, 0.926 - 0.1034], atol=1e-12)
    lengths = {name: np.linalg.norm(end - start) for name, start, end in panda.segments(np.zeros(7))}
    np.testing.assert_allclose([lengths["panda_link0"], lengths["panda_link2"],
                                lengths["panda_link3"], lengths["panda_link6"],
                                lengths["panda_link7"]], [0.333, 0.316, 0.0825, 0.088, 0.2104])
    np.testing.assert_allclose(lengths["panda_link4"], np.hypot(0.0825, 0.384))


def test_panda_jacobians_match_finite_differences(panda: PinocchioArm) -> None:
    rng = np.random.default_rng(11)
    for _ in range(4):
        q = random_q(panda, rng)
        jacobians = panda.point_jacobians(q)
        for point in panda.control_points:
            expected = central_difference(lambda qq: panda.point_positions(qq)[point], q)
            np.testing.assert_allclose(jacobians[point], expected, atol=1e-7)
        np.testing.assert_allclose(panda.ee_jacobian(q), jacobians["ee"])


def test_panda_pose_task_jacobian_matches_finite_differences() -> None:
    arm = load_robot({"kind": "panda", "ee_task": "pose"})
    assert arm.ee_task_size == 6
    rng = np.random.default_rng(12)
    for _ in range(3):
        q = random_q(arm, rng)
        jacobian = arm.ee_jacobian(q)
        assert jacobian.shape == (6, 7)
        np.testing.assert_allclose(jacobian[:3], central_difference(lambda qq: arm.ee_pose(qq)[:3], q),
                                   atol=1e-7)
        np.testing.assert_allclose(jacobian[3:], rotation_difference(arm, q), atol=1e-6)


def test_panda_segment_point_jacobian_matches_finite_differences(panda: PinocchioArm) -> None:
    model = pin.buildModelFromUrdf(str(PANDA_URDF))
    data = model.createData()
    rng = np.random.default_rng(13)
    q = random_q(panda, rng)
    pin.forwardKinematics(model, data, q)
    for name, start, end in panda.segments(q):
        joint = model.frames[model.getFrameId(name)].parentJoint
        point = start + rng.uniform(0, 1) * (end - start) + rng.normal(scale=0.05, size=3)
        local = data.oMi[joint].actInv(point)

        def moved(qq: np.ndarray, joint: int = joint, local: np.ndarray = local) -> np.ndarray:
            moved_data = model.createData()
            pin.forwardKinematics(model, moved_data, qq)
            return moved_data.oMi[joint].act(local)

        np.testing.assert_allclose(panda.segment_point_jacobian(q, name, point),
                                   central_difference(moved, q), atol=1e-7)
    np.testing.assert_array_equal(panda.segment_point_jacobian(q, "panda_link0", [0, 0, 0.1]), 0.0)


def test_cached_kinematics_follow_q(panda: PinocchioArm) -> None:
    rng = np.random.default_rng(14)
    q1, q2 = random_q(panda, rng), random_q(panda, rng)
    first = panda.point_jacobians(q1)["panda_link5"]
    panda.point_jacobians(q2)
    np.testing.assert_array_equal(panda.point_jacobians(q1)["panda_link5"], first)
    assert not np.allclose(panda.point_positions(q2)["ee"], panda.point_positions(q1)["ee"])


# -- validation -------------------------------------------------------------------------------------

@pytest.mark.parametrize("robot_factory", [lambda: PlanarArm([1, 1, 1]), panda_arm])
def test_bad_q_and_unknown_segment_raise_invalid_problem(robot_factory) -> None:
    robot = robot_factory()
    with pytest.raises(InvalidProblem, match="q: has 2 values"):
        robot.point_jacobians([0.0, 0.0])
    with pytest.raises(InvalidProblem, match=r"q\[1\]"):
        robot.ee_pose([0.0, np.nan] + [0.0] * (robot.dof - 2))
    with pytest.raises(InvalidProblem, match="'nope'"):
        robot.segment_point_jacobian(np.zeros(robot.dof), "nope", np.zeros(robot.workspace_dim))


def test_build_problem_makes_one_term_per_reference_with_default_bounds() -> None:
    arm = PlanarArm([1, 1, 1])
    problem = build_problem(arm, THETA0, {"link1": [0.0, 1.0], "link2": [0.5, 0.0]},
                            {"link1": 2.0}, [0.1, 0.0])
    assert [t.point for t in problem.terms] == ["link1", "link2"]
    assert [t.weight for t in problem.terms] == [2.0, 1.0]
    np.testing.assert_allclose(problem.terms[0].jacobian, arm.point_jacobians(THETA0)["link1"])
    np.testing.assert_allclose(problem.ee_jacobian, arm.ee_jacobian(THETA0))
    np.testing.assert_array_equal(problem.qdot_max, arm.qdot_max)
    np.testing.assert_array_equal(problem.qdot_min, -arm.qdot_max)
    unbounded = build_problem(arm, THETA0, {}, {}, [0.1, 0.0], use_velocity_limits=False)
    assert unbounded.terms == () and not unbounded.has_bounds
    explicit = build_problem(arm, THETA0, {}, {}, [0.1, 0.0], qdot_max=[2, 2, 2], ee_weight=3.0)
    np.testing.assert_array_equal(explicit.qdot_max, [2, 2, 2])
    np.testing.assert_array_equal(explicit.qdot_min, -arm.qdot_max)
    assert explicit.ee_weight == 3.0


@pytest.mark.parametrize("references, weights, message", [
    ({"elbow": [0, 1]}, {}, "references: unknown control point 'elbow'"),
    ({}, {"wrist": 1.0}, "weights: unknown control point 'wrist'"),
    ({"ee": [0, 1]}, {}, "references: 'ee' is the end-effector"),
    ({"link1": [0, 1, 2]}, {}, "'link1'.velocity: has 3 values"),
    ({"link1": [0, 1]}, {"link1": -1.0}, r"weights\['link1'\]"),
])
def test_build_problem_rejects_bad_references(references, weights, message) -> None:
    with pytest.raises(InvalidProblem, match=message):
        build_problem(PlanarArm([1, 1, 1]), THETA0, references, weights, [0.0, 0.0])


def test_load_robot_builds_each_kind(tmp_path: Path) -> None:
    planar = load_robot({"kind": "planar", "link_lengths": [1, 1, 1], "qdot_max": 0.5})
    assert isinstance(planar, PlanarArm) and planar.dof == 3
    np.testing.assert_array_equal(planar.qdot_max, [0.5] * 3)
    (tmp_path / "arm.urdf").write_text(PLANAR3_URDF.read_text())
    urdf = load_robot({"kind": "urdf", "path": "arm.urdf", "ee_frame": "link3_end",
                       "control_frames": ["link2_end"]}, base_dir=tmp_path)
    assert urdf.control_points == ("link2_end", "ee") and urdf.name == "planar3"
    assert load_robot({"kind": "panda", "name": "left"}).name == "left"


@pytest.mark.parametrize("spec, message", [
    ([1, 2], "robot: expected a table"),
    ({"kind": "scara"}, "robot.kind: unknown kind 'scara'"),
    ({"link_lengths": [1]}, "robot.kind: unknown kind None"),
    ({"kind": "planar"}, "robot.link_lengths: required"),
    ({"kind": "planar", "link_lengths": [1], "lenghts": 2}, "robot.lenghts: unknown key"),
    ({"kind": "planar", "link_lengths": []}, "link_lengths: expected a non-empty list"),
    ({"kind": "planar", "link_lengths": [1, -2]}, r"link_lengths\[1\]: must be finite and > 0"),
    ({"kind": "planar", "link_lengths": [1, 1], "qdot_max": [1, 0]}, r"qdot_max\[1\]"),
    ({"kind": "planar", "link_lengths": [1, 1], "q_min": 1, "q_max": 0}, r"q_min\[0\] = 1.0"),
    ({"kind": "urdf", "path": "/no/such.urdf", "ee_frame": "tip"}, "no such file"),
    ({"kind": "urdf", "path": str(PLANAR3_URDF), "ee_frame": "tip"}, "ee_frame: unknown frame 'tip'"),
    ({"kind": "urdf", "path": str(PLANAR3_URDF), "ee_frame": "link3_end", "control_frames": "link1"},
     "control_frames: expected a list"),
    ({"kind": "urdf", "path": str(PLANAR3_URDF), "ee_frame": "link3_end",
      "control_frames": ["link1", "link9"]}, r"control_frames\[1\]: unknown frame 'link9'"),
    ({"kind": "panda", "ee_task": "orientation"}, "ee_task: unknown task 'orientation'"),
    ({"kind": "panda", "control_frames": ["ee"]}, "'ee' is reserved"),
    ({"kind": "panda", "name": 3}, "robot.name: expected a non-empty string"),
])
def test_load_robot_errors_name_the_key(spec, message) -> None:
    with pytest.raises(InvalidScenario, match=message):
        load_robot(spec)


def test_urdf_with_unsupported_joint_or_bad_file_is_invalid(tmp_path: Path) -> None:
    for joint_type in ("floating", "planar"):
        unsupported = tmp_path / f"{joint_type}.urdf"
        unsupported.write_text(
            '<robot name="wheel"><link name="a"/><link name="b"/>'
            f'<joint name="spin" type="{joint_type}"><parent link="a"/><child link="b"/>'
            '<axis xyz="0 0 1"/></joint></robot>')
        with pytest.raises(InvalidScenario, match="joint 'spin' of type JointModel.* not supported"):
            PinocchioArm(unsupported, ee_frame="b")
    unlimited = tmp_path / "unlimited.urdf"
    unlimited.write_text(
        '<robot name="wheel"><link name="a"/><link name="b"/>'
        '<joint name="spin" type="continuous"><parent link="a"/><child link="b"/>'
        '<axis xyz="0 0 1"/></joint></robot>')
    with pytest.raises(InvalidScenario, match="joint 'spin' has no velocity limit"):
        PinocchioArm(unlimited, ee_frame="b")
    garbage = tmp_path / "garbage.urdf"
    garbage.write_text("<robot")
    with pytest.raises(InvalidScenario, match="cannot be parsed"):
        PinocchioArm(garbage, ee_frame="b")
