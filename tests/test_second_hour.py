"""Issue 29, the second hour with your own arm: what a new user met, each item that can be tested."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCENE = """
name = "inside"
description = "a planar arm starting {where} the safety distance"
duration = 0.3
dt = 0.01
tracking_gain = 5.0
[robot]
kind = "planar"
link_lengths = [1.0, 1.0, 1.0]
[initial]
q0 = [1.2, -1.2, 1.2]
[path]
waypoints = ["start", [1.9, 0.9]]
[[obstacles]]
id = "branch"
kind = "circle"
center = [{x}, 0.95]
radius = 0.05
[constraints]
"""


def _simulate(tmp_path: Path, x: float, where: str) -> subprocess.CompletedProcess[str]:
    scene = tmp_path / f"{where}.toml"
    scene.write_text(SCENE.format(x=x, where=where))
    return subprocess.run([sys.executable, "-m", "qpredund", "simulate", "--scenario", str(scene),
                           "--method", "qp", "--out", str(tmp_path / where)],
                          capture_output=True, text=True, timeout=300)


def test_a_link_starting_inside_the_safety_distance_is_named(tmp_path):
    inside = _simulate(tmp_path, 0.5, "inside")
    assert inside.returncode == 0, inside.stderr
    assert "link link2 starts" in inside.stderr and "inside the safety distance 20 mm" in inside.stderr
    clear = _simulate(tmp_path, -1.5, "outside")
    assert clear.returncode == 0, clear.stderr
    assert "inside the safety distance" not in clear.stderr


def test_model_request_asks_for_the_server_side_algorithm():
    """Item 7: the helper takes the reference law and a world, so a user need not read the .proto."""
    import pytest

    from qpredund.client import model_request
    from qpredund.errors import InvalidRequest
    from qpredund.references import ReferenceLaw
    from qpredund.service.handlers import ServedRobot, model_step
    from qpredund.service.scene import server_reference_term
    from qpredund.service.config import ServeConfig
    from qpredund.geometry import Circle

    law = ReferenceLaw(d_influence=1.0, d_safe=0.05, v_max=0.1)
    request = model_request("planar3", [1.2, -1.2, 1.2], [0.1, 0.0], law=law,
                            law_points=["link1", "link2"], weights={"link2": 0.5},
                            obstacles=[Circle(center=[0.8, 0.5], radius=0.1, id="branch")])
    assert request.references.from_obstacles.d_influence == 1.0
    assert list(request.references.points) == ["link1", "link2"]
    assert dict(request.references.weights) == {"link1": 1.0, "link2": 0.5}
    served = ServedRobot.load(next(e for e in ServeConfig().robots if e.name == "planar3"))
    step = model_step(request, served)
    velocities = {t.point: t.velocity for t in step.reference_terms}
    expected = server_reference_term(request.references, served.robot, served.reference_points
                                     ).velocities(step.state)
    assert set(velocities) == {"link1", "link2"}
    for point, value in expected.items():
        assert (velocities[point] == value).all()
    assert any(abs(v).max() > 0 for v in velocities.values())  # the branch is within d_influence
    named = model_request("planar3", [1.2, -1.2, 1.2], [0.1, 0.0], law=law, world="canopy")
    assert named.world == "canopy"
    with pytest.raises(InvalidRequest, match="world"):
        model_request("planar3", [1.2, -1.2, 1.2], [0.1, 0.0], world="a/b", law=law)
    with pytest.raises(InvalidRequest, match="references: given with law"):
        model_request("planar3", [1.2, -1.2, 1.2], [0.1, 0.0], {"link1": [0.0, 0.1]}, law=law)
    with pytest.raises(InvalidRequest, match="obstacles: given without constraints or law"):
        model_request("planar3", [1.2, -1.2, 1.2], [0.1, 0.0],
                      obstacles=[Circle(center=[0.8, 0.5], radius=0.1, id="branch")])
