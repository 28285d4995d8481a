"""The browser viewer (``qpredund view``): what it draws, the trace it replays, and the page itself
in headless Chromium (a screenshot must show the arm and both kinds of obstacle)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from qpredund.geometry import Circle, clearances
from qpredund.robots import PlanarArm
from qpredund.scenario import load_scenario
from qpredund.simulation import simulate
from qpredund.viewer.frames import arm_frame, lift, witnesses
from qpredund.viewer.recording import load_recording, parse_recording
from qpredund.viewer.render import (ARM_COLOR, DAMPER_COLOR, FLEXIBLE_COLOR, IMPACT_COLOR,
                                    RIGID_COLOR, quaternion_z_to)

pytest.importorskip("viser", reason="the viewer extra (pip install 'qpredund[viewer]')")

from browser_helpers import CHROMIUM, open_page  # noqa: E402

from qpredund.service.process import free_port  # noqa: E402
from qpredund.viewer import server_url, start_server  # noqa: E402
from qpredund.viewer.replay import Replay  # noqa: E402


def needs_chromium() -> None:
    if not CHROMIUM.exists():
        message = f"{CHROMIUM} missing (make test installs Debian's chromium)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


@pytest.fixture(scope="module")
def harvest_trace(tmp_path_factory) -> Path:
    """0.3 s of harvest_panda (Eq. (21)): the Panda, rigid capsules and flexible spheres."""
    scenario = replace(load_scenario("harvest_panda"), duration=0.3)
    path = tmp_path_factory.mktemp("viewer") / "trace.json"
    simulate(scenario, "closed-form").write_json(path)
    return path


# -- what is drawn ---------------------------------------------------------------------------------


def test_planar_points_are_drawn_in_the_vertical_plane():
    assert lift([1.0, 2.0]).tolist() == [1.0, 0.0, 2.0]
    assert lift([1.0, 2.0, 3.0]).tolist() == [1.0, 2.0, 3.0]


@pytest.mark.parametrize("direction", [[0, 0, 1], [0, 0, -1], [1, 0, 0], [0.3, -0.5, 0.8]])
def test_cylinder_rotation_takes_z_to_the_link(direction):
    w, x, y, z = quaternion_z_to(np.array(direction, dtype=float))
    rotation = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    unit = np.array(direction, dtype=float) / np.linalg.norm(direction)
    np.testing.assert_allclose(rotation @ [0.0, 0.0, 1.0], unit, atol=1e-12)


def test_witness_of_a_binding_row_is_the_closest_pair_with_its_clearance():
    robot = PlanarArm([1.0, 1.0, 1.0])
    q = np.radians([180.0, -90.0, 0.0])
    obstacle = Circle([-0.7, 1.2], 0.1, id="branch")
    found = witnesses(robot, q, [obstacle], 0.02,
                      ["damper:link2/branch", "position:joint1/upper", "impact:link9/branch",
                       "damper:link1/elsewhere"])
    assert [(w.kind, w.segment, w.obstacle) for w in found] == [("damper", "link2", "branch")]
    expected = {c.segment: c.distance for c in clearances(robot, q, [obstacle], 0.02)}
    assert found[0].distance == pytest.approx(expected["link2"])
    gap = np.linalg.norm(found[0].on_link - found[0].on_obstacle)
    assert gap == pytest.approx(expected["link2"] + 0.02)      # the link radius is not drawn in
    assert found[0].on_link[1] == 0.0 and "damper link2/branch" in found[0].label


def test_frame_has_every_segment_and_a_reference_arrow_per_referenced_point():
    robot = PlanarArm([1.0, 1.0, 1.0])
    frame = arm_frame(robot, np.radians([180.0, -90.0, 0.0]),
                      references={"link1": np.array([-0.1, 0.1]), "nowhere": np.zeros(2)})
    assert [name for name, _, _ in frame.segments] == [n for n, _, _ in robot.segments(np.zeros(3))]
    assert [(p, v.tolist()) for p, _, v in frame.references] == [("link1", [-0.1, 0.0, 0.1])]


# -- the trace -------------------------------------------------------------------------------------


def test_trace_records_the_scene_and_the_references(harvest_trace):
    data = json.loads(harvest_trace.read_text())
    scene = data["scene"]
    assert scene["robot"]["kind"] == "panda"   # the bundled arm plus its [[robot.frames]]
    assert [f["name"] for f in scene["robot"]["frames"]] == ["panda_leftfinger_tip",
                                                             "panda_rightfinger_tip"]
    assert {o["id"]: o["flexible"] for o in scene["obstacles"]}["leaf_front"] is True
    assert len(data["references"]) == len(data["status"]) == 30
    assert set(data["references"][0]) == set(load_scenario("harvest_panda").law_points)
    recording = parse_recording(data)
    assert recording.frames == 31 and recording.robot.dof == 7
    assert [o.id for o in recording.obstacles] == [o["id"] for o in scene["obstacles"]]
    np.testing.assert_allclose(recording.q, data["q"])
    assert "frame 30/30" in recording.caption(30)


def test_a_trace_without_a_scene_is_refused_with_the_fix(harvest_trace, tmp_path):
    data = json.loads(harvest_trace.read_text())
    del data["scene"]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="scene: missing.*re-run `qpredund simulate"):
        load_recording(old)


def test_view_cli_replays_a_trace_to_its_last_frame(harvest_trace):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    done = subprocess.run(
        [sys.executable, "-m", "qpredund", "view", "--trace", str(harvest_trace), "--port",
         str(free_port()), "--exit-at-end", "--speed", "8", "--duration", "120"],
        capture_output=True, text=True, timeout=180, env=env)
    assert done.returncode == 0, done.stderr
    assert any(line.startswith("http://127.0.0.1:") for line in done.stdout.splitlines())
    assert "replayed 31 states" in done.stderr


def test_view_cli_rejects_a_missing_trace(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    done = subprocess.run([sys.executable, "-m", "qpredund", "view", "--trace",
                           str(tmp_path / "none.json")], capture_output=True, text=True,
                          timeout=60, env=env)
    assert done.returncode == 2 and "cannot read" in done.stderr


# -- the page, in a browser ------------------------------------------------------------------------


#: The 3-D view of a 1024 x 768 page without viser's panel (right) and its software-rendering
#: notice (top left): the panel's blue buttons must not count as the arm.
SCENE_TOP, SCENE_RIGHT = 160, 680


def colour_counts(path: Path, top: int = SCENE_TOP, right: int = SCENE_RIGHT) -> dict[str, int]:
    """Pixels of the scene part of a screenshot near each scene colour, by hue (shading changes
    brightness): the arm (steel blue), rigid obstacles (brown), flexible ones (green, translucent
    on the white background) and witness segments (red or orange)."""
    from PIL import Image

    rgb = np.asarray(Image.open(path).convert("RGB")).astype(int)[top:, :right]
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return {
        "arm": int(((b - r > 50) & (b - g > 15) & (g - r > 20)).sum()),
        "rigid": int(((r - g > 25) & (g - b > 15) & (r < 215)).sum()),
        "flexible": int(((g - r > 25) & (g - b > 20)).sum()),
        "witness": int(((r - g > 60) & (r > 180) & (b < 80)).sum()),
    }


def shows_scene(counts: dict[str, int]) -> bool:
    """The arm and both kinds of obstacle cover > 150 pixels each, witnesses > 20 (thin lines)."""
    return min(counts["arm"], counts["rigid"], counts["flexible"]) > 150 and counts["witness"] > 20


def test_colour_classes_match_the_scene_colours():
    """The classifier above recognises the drawing colours (and not the white background)."""
    from PIL import Image

    import tempfile
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "swatch.png"
        swatch = np.full((4, 4, 3), 255, dtype=np.uint8)
        swatch[0], swatch[1] = ARM_COLOR, RIGID_COLOR
        swatch[2] = (np.array(FLEXIBLE_COLOR) * 0.45 + 255 * 0.55).astype(np.uint8)
        swatch[3, :2], swatch[3, 2:] = DAMPER_COLOR, IMPACT_COLOR
        Image.fromarray(swatch).save(path)
        assert colour_counts(path, 0, 4) == {"arm": 4, "rigid": 4, "flexible": 4, "witness": 4}


def test_page_shows_the_arm_and_the_obstacles_and_replays_to_the_end(harvest_trace, tmp_path):
    needs_chromium()
    data = json.loads(harvest_trace.read_text())
    # Two binding rows on the first step, to see their witnesses (this short run has none).
    data["active_constraints"][0] = ["damper:panda_link6/branch_low",
                                     "impact:panda_link7/leaf_front", "position:panda_joint4/upper"]
    recording = parse_recording(data)
    server = start_server("127.0.0.1", free_port())
    replay = Replay(server, recording, speed=0.25)
    try:
        # The scene graph: one capsule per link segment, one node per obstacle.
        assert set(replay.view.link_names) == {name for name, _, _ in recording.frame(0).segments}
        assert replay.view.obstacle_nodes == [f"/world/obstacles/{o.id}"
                                              for o in recording.obstacles]
        with open_page(server_url(server)) as page:
            page.wait_for("document.body && document.body.innerText.includes('frame 0/30')",
                          timeout=120)
            counts: dict[str, int] = {}
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:   # the scene fades in: poll screenshots
                shot = page.screenshot(tmp_path / "scene.png")
                counts = colour_counts(shot)
                if shows_scene(counts):
                    break
                time.sleep(1.0)
            assert shows_scene(counts), counts
            text = page.evaluate("document.body.innerText")
            assert "damper panda_link6/branch_low" in text and "impact panda_link7/leaf_front" in text
            outside = [u for u in page.requested
                       if not u.startswith(("http://127.0.0.1", "ws://127.0.0.1", "data:",
                                            "blob:"))]
            assert outside == []                 # every asset from the local server
            replay.play()
            assert replay.wait_for_frame(recording.frames - 1, timeout=120)
            assert not replay.playing
            page.wait_for("document.body.innerText.includes('frame 30/30')", timeout=60)
    finally:
        replay.close()
        server.stop()


# -- URDF visual meshes ----------------------------------------------------------------------------


TWO_LINK_URDF = """<robot name="two">
<link name="base"><visual><geometry><box size="0.2 0.2 0.05"/></geometry></visual></link>
<link name="l1"><visual><origin xyz="0 0 0.15"/><geometry><mesh filename="link.stl"/></geometry>
  <material name="red"><color rgba="0.8 0.1 0.1 1"/></material></visual></link>
<link name="l2"><visual><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.03" length="0.3"/>
  </geometry></visual><visual><geometry><mesh filename="missing.stl"/></geometry></visual></link>
<link name="tool"/>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 1 0"/>
  <limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/>
  <axis xyz="0 1 0"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
<joint name="jt" type="fixed"><parent link="l2"/><child link="tool"/><origin xyz="0 0 0.3"/></joint>
</robot>"""


def test_urdf_visual_meshes_are_loaded_and_posed(tmp_path):
    import trimesh

    from qpredund.viewer.meshes import visual_model

    trimesh.creation.box(extents=[0.05, 0.05, 0.3]).export(tmp_path / "link.stl")
    (tmp_path / "two.urdf").write_text(TWO_LINK_URDF)
    visual = visual_model({"kind": "urdf", "path": str(tmp_path / "two.urdf"), "ee_frame": "tool"})
    assert visual is not None
    assert [p.name for p in visual.pieces] == ["base_0", "l1_0", "l2_0"]
    assert visual.skipped == ("l2 (missing.stl)",)           # the missing mesh file
    assert visual.pieces[1].color == (204, 26, 26)           # its URDF material
    assert len(visual.pieces[1].faces) == 12                 # the STL box
    poses = visual.poses([np.pi / 2, 0.0])
    # l1's mesh is 0.15 m up its link; joint 1 turns +90 deg about y: it points along +x.
    np.testing.assert_allclose(poses[1][0], [0.15, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(poses[2][0], [0.45, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(poses[1][1], [np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0],
                               atol=1e-12)
    assert visual_model({"kind": "panda"}) is None           # the bundled URDF has no <visual>
    assert visual_model({"kind": "planar", "link_lengths": [1.0]}) is None


def test_a_point_cloud_in_a_scenario_is_recorded_and_replayed_as_points():
    from qpredund.geometry import PointCloud

    rng = np.random.default_rng(1)
    cloud = PointCloud(np.array([0.55, 0.1, 0.45]) + rng.normal(0.0, 0.03, (300, 3)), 0.005,
                       id="leaves", flexible=True, max_impact_speed=0.05, label="leaf")
    base = load_scenario("harvest_panda")
    scenario = replace(base, duration=0.05, obstacles=base.obstacles[:1] + (cloud,))
    recording = parse_recording(json.loads(json.dumps(simulate(scenario, "closed-form").to_dict())))
    trunk, leaves = recording.obstacles
    assert isinstance(leaves, PointCloud) and leaves.label == "leaf" and leaves.flexible
    np.testing.assert_array_equal(leaves.points, cloud.points)
    server = start_server("127.0.0.1", free_port())
    replay = Replay(server, recording)
    try:
        assert replay.view.obstacle_nodes == ["/world/obstacles/trunk", "/world/obstacles/leaves"]
    finally:
        replay.close()
        server.stop()
