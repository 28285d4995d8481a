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
