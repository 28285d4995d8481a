"""Exact clearances from the URDF's collision geometry (coal) and the rows built on them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from qpredund.geometry import Capsule, Sphere, clearances
from qpredund.limits import ConstraintOptions
from qpredund.robots import PinocchioArm, load_robot
from qpredund.step import build_problem

try:
    import example_robot_data
except ImportError:  # the optional extra qpredund[robots] is not installed
    example_robot_data = None
needs_package = pytest.mark.skipif(example_robot_data is None,
                                   reason="needs the extra qpredund[robots] (example-robot-data)")

READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])

#: Two links with primitive collision shapes: a ball of 0.1 m at the end of a 0.5 m arm about z,
#: and a 0.03 m-radius, 0.4 m cylinder along the first link.
PRIMITIVES_URDF = """<robot name="stick">
  <link name="base"/>
  <link name="arm">
    <collision><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.4"/></geometry></collision>
  </link>
  <link name="tip">
    <collision><geometry><sphere radius="0.1"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="arm"/><child link="tip"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
</robot>"""


@pytest.fixture(scope="module")
def stick(tmp_path_factory) -> PinocchioArm:
    path = Path(tmp_path_factory.mktemp("urdf")) / "stick.urdf"
    path.write_text(PRIMITIVES_URDF)
    model = pin.buildModelFromUrdf(str(path))
    geometry = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION)
    return PinocchioArm(model, ee_frame="tip", collision_model=geometry)


def test_primitive_shapes_give_the_analytic_distances(stick: PinocchioArm) -> None:
    q = np.array([0.4, 0.0])
    tip = stick.ee_pose(q)
    ball = Sphere(tip + np.array([0.0, 0.0, 0.35]), 0.05, id="ball")
    found = {c.segment: c for c in clearances(stick, q, [ball])}
    assert set(found) == {"arm", "tip"} and stick.has_collision_geometry
    assert found["tip"].distance == pytest.approx(0.35 - 0.1 - 0.05, abs=1e-6)
    np.testing.assert_allclose(found["tip"].proximity.normal, [0.0, 0.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(found["tip"].proximity.point_on_link, tip + [0.0, 0.0, 0.1], atol=1e-6)
    # the cylinder runs 0.05-0.45 m along the arm, radius 0.03; the ball's centre is 0.05 m beyond
    # its end and 0.35 m above its axis: nearest is the far rim (0.45, 0, 0.03) in the arm frame
    assert found["arm"].distance == pytest.approx(np.hypot(0.05, 0.32) - 0.05, abs=1e-6)
    inflated = {c.segment: c for c in clearances(stick, q, [ball], 0.0, {"tip": 0.02})}
    assert inflated["tip"].distance == pytest.approx(found["tip"].distance - 0.02, abs=1e-12)
    inside = Sphere(tip + np.array([0.0, 0.0, 0.12]), 0.05, id="inside")
    (deep,) = [c for c in clearances(stick, q, [inside]) if c.segment == "tip"]
    assert deep.distance == pytest.approx(0.12 - 0.15, abs=1e-6)    # penetration: negative
    np.testing.assert_allclose(deep.proximity.normal, [0.0, 0.0, -1.0], atol=1e-6)


@needs_package
def test_panda_geometry_follows_the_locked_fingers_and_keeps_every_body() -> None:
    spec = {"kind": "example-robot-data", "model": "panda", "collision_geometry": "exact"}
    wide = load_robot(spec)
    narrow = load_robot(spec | {"locked_joints": {"panda_finger_joint1": 0.0,
                                                  "panda_finger_joint2": 0.0}})
    names = [name for name, _, _ in wide.segments(READY)]
    assert names == [f"panda_link{k}" for k in range(8)]   # zero-length links 1 and 5 kept
    assert wide._collision.object_counts["panda_link7"] == 10   # link 7, hand, 2 x 4 finger boxes
    # a ball just outside the open left finger, on the hand's +y side
    hand = wide.point_positions(READY)["panda_leftfinger_tip"]
    ball = Sphere(hand + np.array([0.0, 0.0, 0.0]) + 0.0, 0.005, id="ball")
    open_d = min(c.distance for c in clearances(wide, READY, [ball]) if c.segment == "panda_link7")
    closed_d = min(c.distance for c in clearances(narrow, READY, [ball])
                   if c.segment == "panda_link7")
    assert open_d < 0.0 < closed_d   # inside the open finger, clear of the closed one


@needs_package
@pytest.mark.parametrize("model", ["panda", "ur5", "kinova"])
def test_approach_rows_predict_the_clearance_change(model: str) -> None:
    """For a small joint motion qd dt, the change of every coal clearance is -row . qd dt to first
    order: the witness point and normal are right and the Jacobian is of that point on that body."""
    arm = load_robot({"kind": "example-robot-data", "model": model, "collision_geometry": "exact"})
    rng = np.random.default_rng(3)
    low = np.where(np.isfinite(arm.q_min), arm.q_min, -np.pi)
    high = np.where(np.isfinite(arm.q_max), arm.q_max, np.pi)
    q = 0.5 * (low + high) + 0.2 * (high - low) * rng.uniform(-1, 1, arm.dof)
    ee = arm.ee_pose(q)[:3]
    obstacles = [Sphere(ee + [0.12, 0.05, -0.05], 0.03, id="ball"),
                 Capsule(ee + [-0.3, 0.15, 0.1], ee + [0.3, 0.15, 0.1], 0.02, id="branch")]
    from qpredund.limits.collision import approach_row

    base = clearances(arm, q, obstacles)
    qd = rng.normal(size=arm.dof)
    step = 1e-6
    moved = clearances(arm, q + step * qd, obstacles)
    checked = 0
    for before, after in zip(base, moved):
        if arm._collision.object_counts[before.segment] == 0 or before.distance > 0.5:
            continue
        predicted = -(approach_row(arm, q, before) @ qd) * step
        assert after.distance - before.distance == pytest.approx(predicted, abs=2e-9 + 1e-3 * abs(predicted)), (
            f"{model}: {before.segment}/{before.obstacle.id}")
        checked += 1
    assert checked >= 4


@needs_package
def test_damper_rows_use_the_exact_clearance() -> None:
    arm = load_robot({"kind": "example-robot-data", "model": "panda", "collision_geometry": "exact"})
    tcp = arm.ee_pose(READY)
    ball = Sphere(tcp + np.array([0.0, 0.0, -0.08]), 0.02, id="fruit")
    options = ConstraintOptions(position_limits=False, influence_distance=0.15)
    problem = build_problem(arm, READY, {}, {}, [0.0, 0.0, 0.0], obstacles=[ball],
                            constraints=options)
    row = problem.inequality_labels.index("damper:panda_link7/fruit")
    (hand,) = [c for c in clearances(arm, READY, [ball]) if c.segment == "panda_link7"]
    assert hand.distance < 0.15
    d_i, d_s, xi = options.influence_distance, options.safety_distance, options.damper_gain
    assert problem.inequality_bound[row] == pytest.approx(xi * (hand.distance - d_s) / (d_i - d_s))


@needs_package
def test_the_harvest_scene_runs_on_the_vendor_panda_with_its_geometry() -> None:
    """The constrained QP run of harvest_panda for 0.3 s with the vendor Panda (fingers locked open)
    and exact clearances of its collision meshes: traces are per segment, answers are ok."""
    import tomllib
    from dataclasses import replace
    from importlib import resources

    from qpredund import Method, Solver
    from qpredund.scenario import parse_scenario
    from qpredund.simulation import simulate

    data = tomllib.loads(resources.files("qpredund.scenarios").joinpath("harvest_panda.toml")
                         .read_text())
    data["robot"] = {"kind": "example-robot-data", "model": "panda", "collision_geometry": "exact"}
    data["link_radius"] = 0.0
    scenario = replace(parse_scenario(data), duration=0.3)
    trace = simulate(scenario, Method.QP, Solver.OSQP, progress=False)
    assert trace.segment_names == tuple(f"panda_link{k}" for k in range(8))
    assert trace.clearance.shape == (31, 8, len(scenario.obstacles))
    assert all(status.value in ("ok", "scaled") for status in trace.status)
    assert np.all(trace.clearance[:, :, :3] > 0.0)   # the rigid trunk and branches are never touched


@needs_package
@pytest.mark.parametrize("model", ["panda", "ur5", "kinova", "xarm7"])
def test_fitted_capsules_hold_the_geometry(model: str) -> None:
    """Capsules fitted to the collision geometry contain it: for balls scattered about the arm, every
    segment's capsule clearance is at most its exact (coal) clearance; and they are tight: the
    capsule of a segment is never more than 3 cm closer than the geometry to every ball."""
    capsules = load_robot({"kind": "example-robot-data", "model": model,
                           "collision_geometry": "capsules"})
    exact = load_robot({"kind": "example-robot-data", "model": model, "collision_geometry": "exact"})
    assert not capsules.has_collision_geometry and capsules.link_radii
    assert all(0.0 < r < 0.2 for r in capsules.link_radii.values()), capsules.link_radii
    rng = np.random.default_rng(11)
    low = np.where(np.isfinite(capsules.q_min), capsules.q_min, -np.pi)
    high = np.where(np.isfinite(capsules.q_max), capsules.q_max, np.pi)
    q = rng.uniform(low, high)
    centres = [p + rng.normal(scale=0.15, size=3) for _, a, b in capsules.segments(q)
               for p in (a, b)]
    balls = [Sphere(c, 0.02, id=f"ball{k}") for k, c in enumerate(centres)]
    fitted = clearances(capsules, q, balls)
    true = clearances(exact, q, balls)
    gaps = {}
    for c, e in zip(fitted, true):
        assert (c.segment, c.obstacle.id) == (e.segment, e.obstacle.id)
        assert c.distance <= e.distance + 1e-6, f"{model}: {c.segment}/{c.obstacle.id}"
        gaps.setdefault(c.segment, []).append(e.distance - c.distance)
    assert all(min(values) < 0.03 for values in gaps.values()), {k: min(v) for k, v in gaps.items()}


@needs_package
def test_fitted_capsule_segments_move_with_their_bodies() -> None:
    arm = load_robot({"kind": "example-robot-data", "model": "panda", "collision_geometry": "capsules"})
    q = READY + 0.1
    step = 1e-6
    for name, start, end in arm.segments(q):
        x = 0.25 * start + 0.75 * end
        jacobian = arm.segment_point_jacobian(q, name, x)
        for j in range(arm.dof):
            dq = np.zeros(arm.dof)
            dq[j] = step
            moved = {n: (a, b) for n, a, b in arm.segments(q + dq)}[name]
            numeric = (0.25 * moved[0] + 0.75 * moved[1] - x) / step
            np.testing.assert_allclose(jacobian[:, j], numeric, atol=1e-5, err_msg=f"{name}, q{j}")


@needs_package
def test_robot_info_carries_the_fitted_radii() -> None:
    from qpredund.service.config import parse_config
    from qpredund.service.handlers import ServedRobot

    config = parse_config({"robots": [{"name": "ur5", "kind": "example-robot-data", "model": "ur5",
                                       "collision_geometry": "capsules"}]})
    served = ServedRobot.load(config.robots[0])
    info = served.info()
    assert {r.link: r.radius for r in info.link_radii} == served.robot.link_radii
    assert [r.link for r in info.link_radii] == list(info.segments)


def test_a_user_urdf_brings_its_collision_geometry_and_srdf(tmp_path: Path) -> None:
    urdf = tmp_path / "stick.urdf"
    urdf.write_text(PRIMITIVES_URDF)
    srdf = tmp_path / "stick.srdf"
    srdf.write_text('<robot name="stick"><disable_collisions link1="arm" link2="tip" '
                    'reason="Adjacent"/></robot>')
    spec = {"kind": "urdf", "path": "stick.urdf", "ee_frame": "tip", "srdf": "stick.srdf"}
    exact = load_robot(spec | {"collision_geometry": "exact"}, base_dir=tmp_path)
    fitted = load_robot(spec | {"collision_geometry": "capsules"}, base_dir=tmp_path)
    assert exact.has_collision_geometry and exact.disabled_collision_pairs == (("arm", "tip"),)
    assert fitted.link_radii["tip"] == pytest.approx(0.1)
    assert fitted.link_radii["arm"] == pytest.approx(0.03 / np.cos(np.pi / 64))
    with pytest.raises(Exception, match="package_dirs: only used with collision_geometry"):
        load_robot(spec | {"package_dirs": ["meshes"]}, base_dir=tmp_path)


def test_a_recorded_scene_finds_the_urdf_files_from_anywhere(tmp_path: Path) -> None:
    """scene_table makes the robot's relative path, srdf and package_dirs absolute."""
    from qpredund.scenario import parse_scenario, scene_table

    (tmp_path / "stick.urdf").write_text(PRIMITIVES_URDF)
    (tmp_path / "stick.srdf").write_text('<robot name="stick"/>')
    (tmp_path / "meshes").mkdir()
    data = {"duration": 1.0, "dt": 0.01, "tracking_gain": 1.0,
            "robot": {"kind": "urdf", "path": "stick.urdf", "ee_frame": "tip", "srdf": "stick.srdf",
                      "collision_geometry": "capsules", "package_dirs": ["meshes"]},
            "initial": {"q0": [0.1, 0.2]},
            "path": {"waypoints": ["start"], "times": [0.0]}}
    source = tmp_path / "scene.toml"
    scenario = parse_scenario(data, base_dir=tmp_path, source_path=source)
    robot = scene_table(scenario)["robot"]
    assert robot["path"] == str(tmp_path / "stick.urdf")
    assert robot["srdf"] == str(tmp_path / "stick.srdf")
    assert robot["package_dirs"] == [str(tmp_path / "meshes")]
    assert load_robot(robot).link_radii == scenario.robot.link_radii
