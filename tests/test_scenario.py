"""Scenario files (loading, validation naming the key), the quintic path, and the `paper` design.

The ``test_paper_design_*`` tests re-check the kinematic criteria the `paper` scenario was designed
by (before any controller was run on it; see the comments in qpredund/scenarios/paper.toml). They
use forward kinematics, the self-motion manifold and the exact distances only, no method.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from qpredund.errors import InvalidScenario
from qpredund.geometry import segment_proximity
from qpredund.scenario import builtin_names, load_scenario, parse_scenario
from qpredund.trajectory import Trajectory, quintic

PAPER_TOML = Path(__file__).resolve().parents[1] / "qpredund" / "scenarios" / "paper.toml"


def minimal(**overrides):
    data = {
        "duration": 1.0, "dt": 0.1, "tracking_gain": 5.0,
        "robot": {"kind": "planar", "link_lengths": [1.0, 1.0, 1.0]},
        "initial": {"q0_deg": [180.0, -90.0, 0.0]},
        "path": {"waypoints": [[-1.0, 2.0], [-0.5, 2.0]]},
        "references": {"source": "explicit",
                       "points": {"link1": {"direction": [-1.0, 1.0], "magnitude": 0.1}}},
    }
    for key, value in overrides.items():
        if value is None:
            data.pop(key, None)
        else:
            data[key] = value
    return data


# -- the built-in paper scenario --------------------------------------------------------------------


def test_paper_builtin_loads_with_the_papers_start():
    scenario = load_scenario("paper")
    assert "paper" in builtin_names() and "harvest" in builtin_names()
    assert scenario.name == "paper"
    np.testing.assert_allclose(scenario.q0, [math.pi, -math.pi / 2, 0.0])
    np.testing.assert_allclose(scenario.robot.ee_pose(scenario.q0), [-1.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(scenario.path.position(0.0), [-1.0, 2.0])
    np.testing.assert_allclose(scenario.path.position(scenario.duration), [1.0, 2.0])
    assert scenario.steps == 500
    assert [o.id for o in scenario.obstacles] == ["branch"]
    assert not scenario.obstacles[0].flexible
    refs = scenario.references(scenario.q0)
    assert set(refs) == {"link1", "link2"}
    for velocity in refs.values():
        np.testing.assert_allclose(velocity, 0.2 * np.array([-1.0, 1.0]) / math.sqrt(2.0))
    assert scenario.sweep_labels == ("a", "b", "c", "d")
    assert list(scenario.sweep_magnitudes) == sorted(scenario.sweep_magnitudes)


def test_paper_problem_has_the_robots_velocity_bounds():
    scenario = load_scenario("paper")
    problem = scenario.build_problem(scenario.q0, [0.1, 0.0])
    np.testing.assert_allclose(problem.qdot_max, [1.0, 1.0, 1.0])
    np.testing.assert_allclose(problem.qdot_min, [-1.0, -1.0, -1.0])
    assert [t.point for t in problem.terms] == ["link1", "link2"]


def test_sweep_keeps_the_direction_and_sets_the_magnitude():
    scenario = load_scenario("paper")
    for label, magnitude, variant in scenario.sweep():
        assert variant.nominal_magnitude() == magnitude
        for velocity in variant.references(variant.q0).values():
            assert np.linalg.norm(velocity) == pytest.approx(magnitude)
            assert velocity[0] == pytest.approx(-velocity[1])
    assert scenario.with_reference_magnitude(0.0).references(scenario.q0)["link1"].tolist() == [0, 0]


def test_load_by_path_and_builtin_name_agree(tmp_path):
    copy = tmp_path / "mine.toml"
    copy.write_text(PAPER_TOML.read_text())
    a, b = load_scenario("paper"), load_scenario(copy)
    np.testing.assert_array_equal(a.q0, b.q0)
    assert b.name == "paper"  # the file's name key wins over its stem


# -- the design criteria of `paper` (kinematics only) -----------------------------------------------


def _self_motion(robot, ee, samples=720):
    """Configurations putting the planar 3-link ee at ``ee``: link-1 angle sampled, both elbows."""
    out = []
    for angle in np.linspace(-math.pi, math.pi, samples, endpoint=False):
        p1 = np.array([math.cos(angle), math.sin(angle)])
        chord = ee - p1
        length = float(np.linalg.norm(chord))
        if length > 2.0 or length == 0.0:
            continue
        half = math.sqrt(max(0.0, 1.0 - (length / 2.0) ** 2))
        normal = np.array([-chord[1], chord[0]]) / length
        for elbow in (+1, -1):
            p2 = p1 + chord / 2.0 + elbow * half * normal
            a1 = angle
            a2 = math.atan2(p2[1] - p1[1], p2[0] - p1[0])
            a3 = math.atan2(ee[1] - p2[1], ee[0] - p2[0])
            out.append((elbow, np.array([a1, a2 - a1, a3 - a2]), p1, p2))
    return out


def _min_clearance(robot, q, obstacles):
    return min(segment_proximity(start, end, o).distance
               for _, start, end in robot.segments(q) for o in obstacles)


def _attractor(scenario, ee, direction):
    """The maximiser of Phi = sum_i k_i u . p_i over the self-motion manifold at ``ee``."""
    family = _self_motion(scenario.robot, ee)
    u = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    return max(family, key=lambda c: u @ c[2] + u @ c[3])


def test_paper_design_start_and_path_are_clear():
    scenario = load_scenario("paper")
    assert _min_clearance(scenario.robot, scenario.q0, scenario.obstacles) > 1.0
    branch = scenario.obstacles[0]
    path = scenario.path.sample(201)
    assert min(np.linalg.norm(p - branch.center) - branch.radius for p in path) > 0.75


def test_paper_design_branch_blocks_part_of_the_self_motion_but_not_all():
    scenario = load_scenario("paper")
    for s in (0.5, 0.75, 1.0):
        ee = scenario.path.position(s * scenario.duration)
        family = _self_motion(scenario.robot, ee, samples=360)
        blocked = np.mean([_min_clearance(scenario.robot, q, scenario.obstacles) <= 0.0
                           for _, q, _, _ in family])
        assert 0.05 < blocked < 0.5, (s, blocked)


def test_paper_design_reference_direction_leads_into_the_safe_area():
    """The attractor of the (-1, 1) reference keeps >= 0.4 m from the branch; that of "up" does not."""
    scenario = load_scenario("paper")
    clear_up_left, clear_up = [], []
    for s in np.linspace(0.0, 1.0, 9):
        ee = scenario.path.position(s * scenario.duration)
        _, q, _, _ = _attractor(scenario, ee, (-1.0, 1.0))
        clear_up_left.append(_min_clearance(scenario.robot, q, scenario.obstacles))
        _, q, _, _ = _attractor(scenario, ee, (0.0, 1.0))
        clear_up.append(_min_clearance(scenario.robot, q, scenario.obstacles))
    assert min(clear_up_left) > 0.4
    assert min(clear_up) <= 0.0  # why "up" was rejected at design time


# -- validation: every error names its key ----------------------------------------------------------


@pytest.mark.parametrize("overrides, key", [
    ({"extra": 1}, "extra: unknown key"),
    ({"dt": None}, "dt: required"),
    ({"dt": 0.0}, "dt: must be > 0"),
    ({"dt": "fast"}, "dt: expected a number"),
    ({"dt": 2.0}, "dt: 2.0 s is longer than duration"),
    ({"tracking_gain": 30.0}, "tracking_gain: K dt"),
    ({"duration": float("nan")}, "duration: must be finite"),
    ({"initial": {"q0": [0, 0]}}, "initial.q0: has 2 values, expected 3"),
    ({"initial": {"q0": [0, 0, 0], "q0_deg": [0, 0, 0]}}, "initial.q0: give exactly one"),
    ({"initial": {"q0": [0, 100, 0]}}, "initial.q0[1]"),
    ({"robot": {"kind": "delta"}}, "robot.kind"),
    ({"path": {"waypoints": [[0, 0, 0]]}}, "path.waypoints[0]: has 3 values, expected 2"),
    ({"path": {"waypoints": [[-1, 2], [0, 2]], "times": [0.0, 0.0]}}, "path.times[1]"),
    ({"path": {"waypoints": [[-1, 2], [0, 2]], "times": [0.0, 3.0]}}, "path.times: the last waypoint"),
    ({"path": {"waypoints": [[-1, 2], [0, 2]], "time_law": "cubic"}}, "path.time_law"),
    ({"path": {"waypoints": [[-1, 2]], "speed": 1}}, "path.speed: unknown key"),
    ({"obstacles": [{"kind": "box", "center": [0, 0], "radius": 1}]}, "obstacles[0].kind"),
    ({"obstacles": [{"kind": "circle", "center": [0, 0]}]}, "obstacles[0].radius: required"),
    ({"obstacles": [{"kind": "circle", "center": [0, 0], "radius": -1}]}, "obstacles[0].radius"),
    ({"obstacles": [{"kind": "sphere", "center": [0, 0, 0], "radius": 1}]}, "obstacles[0].kind"),
    ({"obstacles": [{"kind": "circle", "center": [0, 0], "radius": 1, "id": "x"},
                    {"kind": "circle", "center": [1, 0], "radius": 1, "id": "x"}]},
     "obstacles[1].id: duplicate"),
    ({"obstacles": [{"kind": "circle", "center": [0, 0], "radius": 1, "max_impact_speed": 1.0}]},
     "obstacles[0]: circle"),
    ({"references": {"source": "magic"}}, "references.source"),
    ({"references": {"source": "explicit", "points": {"ee": {"direction": [1, 0], "magnitude": 1}}}},
     "references.points.ee: 'ee' is the end-effector"),
    ({"references": {"source": "explicit", "points": {"link3": {"direction": [1, 0], "magnitude": 1}}}},
     "references.points.link3: 'link3' is the end-effector"),
    ({"references": {"source": "explicit", "points": {"link9": {"direction": [1, 0], "magnitude": 1}}}},
     "references.points.link9: unknown control point"),
    ({"references": {"source": "explicit", "points": {"link1": {"direction": [1, 0]}}}},
     "references.points.link1.magnitude: required"),
    ({"references": {"source": "explicit", "points": {"link1": {"direction": [0, 0], "magnitude": 1}}}},
     "references.points.link1.direction: zero vector"),
    ({"references": {"source": "obstacles", "d_influence": 0.1, "d_safe": 0.2, "v_max": 1}},
     "reference.d_safe"),
    ({"references": {"source": "obstacles", "d_influence": 0.3, "d_safe": 0.1}},
     "references.v_max: required"),
    ({"weights": {"link7": 1.0}}, "weights.link7: unknown control point"),
    ({"weights": {"link1": -1.0}}, "weights.link1: must be >= 0"),
    ({"limits": {"qdot_max": [1, 1]}}, "limits.qdot_max: has 2 values"),
    ({"limits": {"qdot_min": 2.0}}, "limits.qdot_min[0]"),
    ({"limits": {"use_velocity_limits": "yes"}}, "limits.use_velocity_limits"),
    ({"sweep": {"reference_magnitudes": [0.1, 0.2], "labels": ["a"]}}, "sweep.labels: has 1"),
    ({"sweep": {"reference_magnitudes": [-0.1]}}, "sweep.reference_magnitudes[0]"),
    ({"sweep": {"values": [1]}}, "sweep.reference_magnitudes: required"),
])
def test_invalid_scenarios_name_the_key(overrides, key):
    with pytest.raises(InvalidScenario) as info:
        parse_scenario(minimal(**overrides))
    assert key in str(info.value)


def test_sweep_needs_explicit_references():
    data = minimal(references={"source": "none"}, sweep={"reference_magnitudes": [0.1]})
    with pytest.raises(InvalidScenario, match="sweep.reference_magnitudes: needs"):
        parse_scenario(data)
    with pytest.raises(InvalidScenario, match="explicit references only"):
        parse_scenario(minimal(references={"source": "none"})).with_reference_magnitude(0.1)


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text("duration = [")
    with pytest.raises(InvalidScenario, match="broken.toml: not valid TOML"):
        load_scenario(bad)
    wrong = tmp_path / "wrong.toml"
    wrong.write_text(PAPER_TOML.read_text().replace("dt = 0.01", "dt = -0.01"))
    with pytest.raises(InvalidScenario, match=r"wrong.toml: dt: must be > 0"):
        load_scenario(wrong)
    with pytest.raises(InvalidScenario, match="unknown built-in 'nope'"):
        load_scenario("nope")
    with pytest.raises(InvalidScenario, match="cannot read"):
        load_scenario(tmp_path / "missing.toml")


def test_obstacle_reference_source_and_flexible_obstacles():
    scenario = load_scenario("harvest")
    assert scenario.reference_source == "obstacles"
    assert scenario.referenced_points == ("link1", "link2")
    leaves = [o for o in scenario.obstacles if o.id == "leaves"][0]
    assert leaves.flexible and leaves.max_impact_speed == pytest.approx(0.1)
    refs = scenario.references(scenario.q0)
    assert set(refs) == {"link1", "link2"}
    data = minimal(references={"source": "obstacles", "d_influence": 0.5, "d_safe": 0.1,
                               "v_max": 0.2, "points": ["link2"]},
                   obstacles=[{"kind": "circle", "center": [-1.3, 1.0], "radius": 0.1}])
    scenario = parse_scenario(data)
    refs = scenario.references(scenario.q0)
    assert list(refs) == ["link2"]
    assert refs["link2"][0] > 0.0  # pushed away from the obstacle on its left


# -- the time law -----------------------------------------------------------------------------------


def test_quintic_is_rest_to_rest():
    assert quintic(0.0) == (0.0, 0.0, 0.0)
    assert quintic(1.0) == pytest.approx((1.0, 0.0, 0.0))
    assert quintic(0.5)[0] == pytest.approx(0.5)
    s = np.linspace(0.0, 1.0, 2001)
    sigma = np.array([quintic(v)[0] for v in s])
    assert np.all(np.diff(sigma) >= 0.0)
    np.testing.assert_allclose(np.gradient(sigma, s)[5:-5],
                               [quintic(v)[1] for v in s[5:-5]], atol=1e-5)


def test_trajectory_segments_stop_at_each_waypoint_and_hold_after():
    path = Trajectory.through([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]], duration=3.0)
    np.testing.assert_allclose(path.times, [0.0, 1.0, 3.0])
    x, v, a = path(1.0)
    np.testing.assert_allclose(x, [1.0, 0.0])
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    np.testing.assert_allclose(a, 0.0, atol=1e-12)
    x, v, _ = path(2.0)
    np.testing.assert_allclose(x, [1.0, 1.0])
    assert v[1] == pytest.approx(1.875 * 2.0 / 2.0)  # quintic peak speed 15/8 L/T
    x, v, a = path(10.0)
    np.testing.assert_allclose(x, [1.0, 2.0])
    assert not v.any() and not a.any()
    t = np.linspace(0.0, 3.0, 3001)
    xs = np.array([path.position(v) for v in t])
    vs = np.array([path.velocity(v) for v in t])
    np.testing.assert_allclose(np.gradient(xs, t, axis=0)[2:-2], vs[2:-2], atol=1e-4)


def test_trajectory_validation():
    with pytest.raises(InvalidScenario, match="path.times"):
        Trajectory.through([[0, 0], [1, 0]])
    with pytest.raises(InvalidScenario, match="repeated waypoint"):
        Trajectory.through([[0, 0], [0, 0], [1, 0]], duration=1.0)
    with pytest.raises(InvalidScenario, match=r"path.times\[0\]"):
        Trajectory.through([[0, 0], [1, 0]], [-1.0, 1.0])
    single = Trajectory.through([[0.5, 0.5]])
    np.testing.assert_allclose(single.position(3.0), [0.5, 0.5])
