"""``qpredund robots`` (issue 29, item 4): the arms by name, and one model's joints, limits and frames."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "qpredund", "robots", *args],
                          capture_output=True, text=True, timeout=300)


def test_list_names_every_supported_arm():
    from qpredund.robots.catalog import ARMS

    done = run("--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["example-robot-data"] == sorted(ARMS)


def test_describe_kinova_joints_limits_frames_and_a_start_inside_the_limits():
    done = run("kinova", "--json")
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert data["dof"] == 6
    joints = {j["name"]: j for j in data["joints"]}
    assert joints["j2s6s200_joint_1"]["continuous"] and not joints["j2s6s200_joint_2"]["continuous"]
    assert joints["j2s6s200_joint_2"]["q_min"] == pytest.approx(0.8203, abs=1e-3)
    for j, value in zip(data["joints"], data["q_middle"]):
        assert j["q_min"] <= value <= j["q_max"]
    frames = {f["name"]: f["joint"] for f in data["frames"]}
    assert frames["j2s6s200_link_3"] == "j2s6s200_joint_3"
    assert "j2s6s200_link_finger_tip_1" in data["control_points"]
    text = run("kinova").stdout
    assert "continuous" in text and "j2s6s200_link_3  (j2s6s200_joint_3, BODY)" in text


def test_unknown_name_is_refused_with_the_known_ones():
    done = run("jaco")
    assert done.returncode == 2
    assert "unknown arm 'jaco'" in done.stderr and "kinova" in done.stderr
