"""The MuJoCo engine (issue 26): scenes run in physics with the arms' collision shapes and torque
limits, through the same Servo step as the kinematic engine.

`make test` installs the extra and sets QPREDUND_REQUIRE_MUJOCO=1, so there a missing mujoco is a
failure, not a skip.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

if os.environ.get("QPREDUND_REQUIRE_MUJOCO") == "1":
    import mujoco  # noqa: F401  (make test installs qpredund[mujoco]: never skip there)
else:
    pytest.importorskip("mujoco")

from qpredund.errors import InvalidScenario
from qpredund.scenario import load_scenario
from qpredund.experiments.scenes import FINAL_TARGET_TOLERANCE, done_when_misses, final_target_error, scene_row, \
    scene_runs
from qpredund.sim.mujoco_engine import TRACKING_BOUND, MujocoOptions
from qpredund.sim.mujoco_model import DEFAULT_SERVO, SERVOS, build_model
from qpredund.simulation import simulate
from qpredund.viewer.recording import parse_recording

REPO = Path(__file__).resolve().parents[1]
CONFIGS = REPO / "configs"


def physics_failures(trace, scenario) -> list[str]:
    """What the MuJoCo tests require of a safe run, as failures (empty: it passed): no rigid
    contact in MuJoCo, no flexible obstacle hit faster than its limit, the target reached and the
    joint velocities tracked within TRACKING_BOUND."""
    physics = trace.physics
    failures = []
    if physics.rigid_contact_steps:
        failures.append(f"{physics.rigid_contact_steps} physics steps of rigid contact")
    if physics.impacts_over_limit:
        failures.append(f"{physics.impacts_over_limit} impacts over the limit")
    error = final_target_error(trace, scenario)
    if error > FINAL_TARGET_TOLERANCE:
        failures.append(f"{error * 1e3:.2f} mm from the target")
    if physics.max_tracking_error > TRACKING_BOUND:
        failures.append(f"tracking error {physics.max_tracking_error:.3g} rad/s")
    return failures


@pytest.fixture(scope="module")
def harvest():
    scenario = load_scenario("harvest_panda")
    return scenario, simulate(scenario, "qp", "daqp", engine="mujoco")


@pytest.fixture(scope="module")
def collide():
    """ur5_branch without collision rows (the QP with velocity limits only), to 2.2 s: the forearm
    reaches the branch at 1.8 s."""
    scenario = dataclasses.replace(load_scenario(CONFIGS / "ur5_branch.toml"), duration=2.2)
    assert scenario.constraints is None
    return scenario, simulate(scenario, "qp", "daqp", engine="mujoco")


# -- the scenes that claim safety --------------------------------------------------------------------


def test_harvest_panda_in_mujoco(harvest):
    scenario, trace = harvest
    physics = trace.physics
    assert trace.engine == "mujoco" and "example-robot-data panda" in physics.model
    assert physics.rigid_contact_steps == 0 and physics.min_distance(rigid_only=True) > 0.0
    assert final_target_error(trace, scenario) <= FINAL_TARGET_TOLERANCE
    assert physics.max_tracking_error <= TRACKING_BOUND
    assert physics.saturated_steps == 0
    assert trace.path_done
    # the leaf in front of the fruit is brushed (the path goes through it), in MuJoCo too
    assert physics.contacts()["leaf_front"] > 0


@pytest.mark.xfail(strict=True, reason="finding of issue 26: the Panda's hand housing strikes "
                                       "leaf_front at 0.088 m/s (limit 0.05) where the link model's "
                                       "one witness point per segment is already inside the leaf")
def test_harvest_panda_impacts_within_limits_in_mujoco(harvest):
    scenario, trace = harvest
    assert trace.physics.impacts_over_limit == 0


def test_harvest_panda_impact_finding_is_reported(harvest):
    """The finding above, as the run reports it (its trouble, the scenes' "Done when"): the impact
    rows held their own measure (the link model's approach speed within 0.05 m/s), but the hand
    body came into contact in MuJoCo faster, while the capsule of its segment already overlapped
    the leaf (the rows see one witness point per segment and obstacle)."""
    scenario, trace = harvest
    physics = trace.physics
    assert trace.max_impact_speed() <= 0.05 + 1e-6
    worst = max((e for e in physics.events if e.obstacle == "leaf_front"), key=lambda e: e.speed)
    assert worst.body == "panda_hand" and worst.speed > 0.05
    assert worst.model_clearance < 0.0
    assert any("impacts over the limit" in reason for reason in trace.trouble())
    run = next(r for r in scene_runs(scenario) if r.constraints == "collision+limits")
    row = scene_row(run, trace)
    assert row["physics"]["impacts_over_limit"] == physics.impacts_over_limit
    assert any(miss.startswith("mujoco: ") and "impacts over the limit" in miss
               for miss in done_when_misses(row))


def test_ur5_scene_in_mujoco():
    scenario = load_scenario(CONFIGS / "ur5_branch_down.toml")
    trace = simulate(scenario, "qp", "daqp", engine="mujoco")
    assert "kinematic twin of ur5.urdf" in trace.physics.model
    assert physics_failures(trace, scenario) == []
    assert trace.physics.min_distance(rigid_only=True) > 0.0


def test_a_scene_built_to_collide_collides_in_mujoco(collide):
    """Without the collision rows the UR5's forearm runs into the branch: MuJoCo says so, where
    the link model (4 cm capsules) still saw a clearance; the safe scenes' check fails on it."""
    scenario, trace = collide
    physics = trace.physics
    assert physics.rigid_contact_steps > 0
    first = physics.events[0]
    assert first.kind == "rigid" and first.obstacle == "branch" and first.body == "forearm_link"
    assert first.model_clearance > 0.0
    assert any("physics steps of rigid contact" in f for f in physics_failures(trace, scenario))
    assert any(reason.startswith("mujoco: ") and "rigid contact" in reason
               for reason in trace.trouble())


def test_kinematic_and_mujoco_agree_without_obstacles():
    """The obstacle-free path (harvest_panda's first 3 s, to the pre-grasp point): the hand within
    v_peak T of the kinematic run's at every state (v_peak the path's peak speed, T the servo's
    time constant: the lag of a first-order servo) and the joints within 0.01 rad."""
    scenario = dataclasses.replace(load_scenario("harvest_panda"), obstacles=(), duration=3.0)
    kinematic = simulate(scenario, "qp", "daqp")
    physical = simulate(scenario, "qp", "daqp", engine="mujoco")
    assert kinematic.qdot.shape == physical.qdot.shape
    times = np.linspace(0.0, 3.0, 301)
    peak = max(float(np.linalg.norm(scenario.path(t)[1])) for t in times)
    bound = peak * SERVOS["panda"].time_constant
    gap = np.linalg.norm(kinematic.x - physical.x, axis=1)
    assert float(np.max(gap)) <= bound, (float(np.max(gap)), bound)
    assert float(np.max(np.abs(kinematic.q - physical.q))) <= 0.01
    assert physical.physics.max_tracking_error <= TRACKING_BOUND


def test_mujoco_trace_replays_and_serialises(collide):
    scenario, trace = collide
    data = json.loads(json.dumps(trace.to_dict(), allow_nan=False))
    assert data["engine"] == "mujoco"
    physics = data["physics"]
    steps = trace.qdot.shape[0]
    assert np.asarray(physics["qdot_achieved"]).shape == trace.qdot.shape
    assert np.asarray(physics["distance"]).shape == (steps + 1, len(scenario.obstacles))
    assert physics["events"][0]["obstacle"] == "branch"
    recording = parse_recording(data)
    assert recording.frames == steps + 1
    assert data["summary"]["physics"]["rigid_contact_steps"] == trace.physics.rigid_contact_steps


def test_servo_gains_follow_the_arm_inertia():
    """kv_j = max M_jj / T: the Panda's shoulder joints get larger gains than its wrist, and the
    torque limits are the URDF's efforts."""
    model = build_model(load_scenario("harvest_panda"))
    assert model.servo == SERVOS["panda"]
    assert np.all(model.kv[:4] > model.kv[4:].max())
    assert model.torque_limit.tolist() == [87.0] * 4 + [12.0] * 3
    assert DEFAULT_SERVO.time_constant > 0.0


# -- bad input: messages naming the scene, the link or the joint -------------------------------------


def test_planar_scene_is_refused_naming_it():
    with pytest.raises(InvalidScenario, match="scene 'paper': robot kind 'planar' is a 2-D arm"):
        simulate(load_scenario("paper"), "qp", engine="mujoco")


def test_cli_refuses_planar_and_reports_tracking(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-m", "qpredund", "simulate", "--engine", "mujoco",
                           "--scenario", "paper", "--out", str(tmp_path)], capture_output=True,
                          text=True, env=env, timeout=120)
    assert done.returncode == 2
    assert "scene 'paper'" in done.stderr and "Traceback" not in done.stderr
    with pytest.raises(InvalidScenario, match="physics.physics_dt"):
        MujocoOptions(physics_dt=0.003).substeps(0.01)


def test_scenes_lists_what_mujoco_cannot_run(capsys):
    from qpredund.cli import main

    assert main(["scenes", "--engine", "mujoco", "--only", "paper:a", "--check"]) == 0
    out = capsys.readouterr().out
    assert "paper:a: not run with --engine mujoco: scene 'paper': robot kind 'planar'" in out
    assert "0 of 0 runs meet every criterion; 1 scenes not run" in out


URDF = """\
<?xml version="1.0"?>
<robot name="arm2">
  <link name="base"/>
  <link name="link1">{collision1}{inertial}</link>
  <link name="link2">{collision2}{inertial}</link>
  <link name="tool"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="{effort}" velocity="2"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/><child link="tool"/><origin xyz="0.3 0 0"/>
  </joint>
</robot>
"""
BOX = '<collision><geometry><box size="0.3 0.05 0.05"/></geometry></collision>'
INERTIAL = ('<inertial><mass value="1"/>'
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>')


def small_scene(tmp_path, *, collision1=BOX, collision2=BOX, inertial=INERTIAL, effort="10"):
    (tmp_path / "arm2.urdf").write_text(URDF.format(collision1=collision1, collision2=collision2,
                                                    inertial=inertial, effort=effort))
    (tmp_path / "arm2.toml").write_text(textwrap.dedent("""\
        name = "arm2_scene"
        duration = 0.2
        dt = 0.01
        tracking_gain = 20.0
        [robot]
        kind = "urdf"
        path = "arm2.urdf"
        ee_frame = "tool"
        control_frames = ["link2"]
        [initial]
        q0 = [0.0, 0.3]
        [path]
        waypoints = ["start", [0.5, 0.05, -0.05]]
        [[obstacles]]
        id = "post"
        kind = "sphere"
        center = [0.0, 0.6, 0.1]
        radius = 0.05
        """))
    return load_scenario(tmp_path / "arm2.toml")


def test_own_urdf_runs_with_its_collision_shapes(tmp_path):
    scenario = small_scene(tmp_path)
    trace = simulate(scenario, "qp", "daqp", engine="mujoco")
    assert trace.physics.model.startswith("arm2.urdf (its collision shapes)")
    assert trace.physics.torque_limit.tolist() == [10.0, 10.0]
    assert trace.physics.min_distance() > 0.0


def test_missing_mesh_names_the_link(tmp_path):
    mesh = '<collision><geometry><mesh filename="package://nowhere/link1.stl"/></geometry></collision>'
    with pytest.raises(InvalidScenario, match=r"link 'link1': collision mesh .* not found"):
        simulate(small_scene(tmp_path, collision1=mesh), "qp", engine="mujoco")


def test_arm_without_torque_limits_names_the_joint(tmp_path):
    with pytest.raises(InvalidScenario, match=r"scene 'arm2_scene': arm2.urdf: joint 'j1' has no "
                                              r"torque limit"):
        simulate(small_scene(tmp_path, effort="0"), "qp", engine="mujoco")


@pytest.mark.parametrize("name, content, message", [
    # a format MuJoCo does not read (the Panda's visual meshes are .dae): refused before MuJoCo
    ("link1.dae", "<COLLADA/>", r"scene 'arm2_scene': arm2.urdf: link 'link1': collision mesh "
                                r"'link1.dae' is a .dae file, which MuJoCo cannot read"),
    # an STL without a valid header: MuJoCo's own refusal, naming the scene and the link
    ("link1.stl", "solid broken\nendsolid\n", r"scene 'arm2_scene': MuJoCo cannot compile "
                                               r"arm2.urdf \(link 'link1'\) \(.*STL"),
])
def test_mesh_mujoco_cannot_read_names_the_scene_and_link(tmp_path, name, content, message):
    (tmp_path / name).write_text(content)
    mesh = f'<collision><geometry><mesh filename="{name}"/></geometry></collision>'
    with pytest.raises(InvalidScenario, match=message):
        simulate(small_scene(tmp_path, collision1=mesh), "qp", engine="mujoco")


def test_kinematics_only_urdf_without_a_twin_is_refused(tmp_path):
    scenario = small_scene(tmp_path, collision1="", collision2="")
    with pytest.raises(InvalidScenario, match=r"arm2.urdf has no <collision> shapes"):
        simulate(scenario, "qp", engine="mujoco")
