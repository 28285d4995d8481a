"""Reference velocities: the obstacle law (zero outside, monotonic, capped, away) and explicit ones."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from qpredund.errors import InvalidScenario
from qpredund.geometry import Capsule, Circle, Sphere, point_proximity
from qpredund.references import ReferenceLaw, explicit_references
from qpredund.robots import PlanarArm, panda_arm
from qpredund.step import build_problem

THETA0 = np.array([np.pi, -np.pi / 2, 0.0])  # link1 end (-1, 0), link2 end (-1, 1), ee (-1, 2)
ARM = PlanarArm([1, 1, 1])


def law(profile: str = "linear", **overrides) -> ReferenceLaw:
    parameters = dict(d_influence=0.5, d_safe=0.1, v_max=0.2, profile=profile)
    parameters.update(overrides)
    return ReferenceLaw(**parameters)


@pytest.mark.parametrize("profile", ["linear", "smoothstep"])
def test_speed_fraction_is_zero_outside_full_inside_and_monotonic(profile: str) -> None:
    reference = law(profile)
    distances = np.linspace(-0.3, 1.0, 1301)
    fractions = np.array([reference.speed_fraction(d) for d in distances])
    assert np.all(np.diff(fractions) <= 0.0)
    assert np.all(fractions[distances >= 0.5] == 0.0)
    assert np.all(fractions[distances <= 0.1] == 1.0)
    inside = (distances > 0.11) & (distances < 0.49)
    assert np.all((fractions[inside] > 0.0) & (fractions[inside] < 1.0))
    assert reference.speed_fraction(0.3) == pytest.approx(0.5)  # both profiles: half way, half speed


def test_linear_profile_is_the_clipped_ramp() -> None:
    reference = law()
    for distance in (0.45, 0.3, 0.2):
        assert reference.speed_fraction(distance) == pytest.approx((0.5 - distance) / 0.4)


def test_point_far_from_every_obstacle_keeps_still() -> None:
    references = law()(ARM, THETA0, [Circle([3.0, 3.0], 0.2, "far")])
    assert set(references) == {"link1", "link2", "link3"}  # every control point but the ee
    for velocity in references.values():
        np.testing.assert_array_equal(velocity, [0.0, 0.0])
    np.testing.assert_array_equal(law()(ARM, THETA0, [])["link2"], [0.0, 0.0])


def test_reference_points_away_from_the_nearest_obstacle_point() -> None:
    fruit = Circle([-1.0, 0.7], 0.1, "fruit")  # 0.2 m below the link2 end (-1, 1)
    velocity = law()(ARM, THETA0, [fruit])["link2"]
    np.testing.assert_allclose(velocity / np.linalg.norm(velocity), [0.0, 1.0], atol=1e-12)
    assert np.linalg.norm(velocity) == pytest.approx(0.2 * (0.5 - 0.2) / 0.4)


def test_speed_grows_as_the_obstacle_comes_closer_and_is_capped() -> None:
    speeds = []
    for gap in (0.6, 0.45, 0.3, 0.15, 0.05, -0.05):
        obstacle = Circle([-1.0 + 0.1 + gap, 1.0], 0.1, "fruit")
        speeds.append(np.linalg.norm(law()(ARM, THETA0, [obstacle])["link2"]))
    assert speeds[0] == 0.0
    assert all(a <= b for a, b in zip(speeds, speeds[1:]))
    assert speeds[-1] == pytest.approx(0.2) and speeds[-2] == pytest.approx(0.2)


def test_several_obstacles_sum_and_the_sum_is_capped() -> None:
    below = Circle([-1.0, 0.85], 0.05, "below")  # 0.1 m: full speed, +y
    left = Circle([-1.15, 1.0], 0.05, "left")     # 0.1 m: full speed, +x
    velocity = law()(ARM, THETA0, [below, left])["link2"]
    assert np.linalg.norm(velocity) == pytest.approx(0.2)  # capped, not 0.2 * sqrt(2)
    np.testing.assert_allclose(velocity / np.linalg.norm(velocity), [np.sqrt(0.5), np.sqrt(0.5)])
    below_weak = Circle([-1.0, 0.6], 0.05, "below_weak")  # 0.35 m: 0.075 m/s, +y
    right_weak = Circle([-0.6, 1.0], 0.05, "right_weak")  # 0.35 m: 0.075 m/s, -x
    combined = law()(ARM, THETA0, [below_weak, right_weak])["link2"]  # 0.106 m/s: under the cap
    np.testing.assert_allclose(combined, [-0.075, 0.075])


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.floats(-2.5, 2.5), st.floats(-2.5, 2.5), st.floats(0.0, 0.4)),
                min_size=1, max_size=4),
       st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3),
       st.sampled_from(["linear", "smoothstep"]))
def test_law_properties_on_random_scenes(circles, q, profile: str) -> None:
    obstacles = [Circle([x, y], r, f"c{i}") for i, (x, y, r) in enumerate(circles)]
    reference = law(profile, point_speed_limits={"link1": 0.05})
    references = reference(ARM, q, obstacles)
    positions = ARM.point_positions(q)
    for point, velocity in references.items():
        limit = reference.speed_limit(point)
        assert np.linalg.norm(velocity) <= limit * (1 + 1e-12)
        proximities = [point_proximity(positions[point], o) for o in obstacles]
        if all(p.distance >= 0.5 for p in proximities):
            np.testing.assert_array_equal(velocity, 0.0)
        if len(obstacles) == 1:  # one obstacle: straight away from it
            np.testing.assert_allclose(
                velocity, limit * reference.speed_fraction(proximities[0].distance)
                * proximities[0].normal, atol=1e-15)


def test_law_works_in_3d_with_capsules_and_per_point_limits() -> None:
    panda = panda_arm()
    q = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.7])
    elbow = panda.point_positions(q)["panda_link4"]
    branch = Capsule(elbow + [0.0, -1.0, 0.25], elbow + [0.0, 1.0, 0.25], 0.05, "branch")
    reference = law(point_speed_limits={"panda_link4": 0.1})  # 0.2 m under the branch: 0.75 v_max
    references = reference(panda, q, [branch, Sphere([5, 5, 5], 0.1, "far")])
    assert "ee" not in references and set(references) == set(panda.control_points) - {"ee"}
    np.testing.assert_allclose(references["panda_link4"], [0.0, 0.0, -0.1 * 0.75], atol=1e-12)
    problem = build_problem(panda, q, references, {}, np.zeros(3))
    assert len(problem.terms) == len(references)


@pytest.mark.parametrize("parameters, message", [
    (dict(d_influence=0.0), "reference.d_influence: must be finite and > 0"),
    (dict(d_safe=0.5), "reference.d_safe: 0.5 m must be below d_influence = 0.5 m"),
    (dict(d_safe=-0.1), "reference.d_safe: must be finite and >= 0"),
    (dict(v_max=float("inf")), "reference.v_max: must be finite"),
    (dict(profile="cubic"), "reference.profile: unknown profile 'cubic'"),
    (dict(point_speed_limits={"link1": -1}), r"point_speed_limits\['link1'\]: must be finite"),
    (dict(point_speed_limits=3), "point_speed_limits: expected a table"),
])
def test_bad_law_parameters_raise_invalid_scenario(parameters, message) -> None:
    with pytest.raises(InvalidScenario, match=message):
        law(**parameters)


def test_law_rejects_unknown_points_and_wrong_dimension_obstacles() -> None:
    with pytest.raises(InvalidScenario, match="unknown control point 'elbow'"):
        law(point_speed_limits={"elbow": 0.1})(ARM, THETA0, [])
    with pytest.raises(InvalidScenario, match="is 3-D"):
        law()(ARM, THETA0, [Sphere([0, 0, 0], 0.1, "ball")])


def test_law_is_a_hashable_value() -> None:
    assert law(point_speed_limits={"link1": 0.1}) == law(point_speed_limits={"link1": 0.1})
    assert hash(law()) == hash(law())
    assert law().point_speed_limits == ()


def test_explicit_references_normalise_and_scale() -> None:
    references = explicit_references({"link1": [0.0, 2.0], "link2": [3.0, 4.0]},
                                     {"link1": 0.1, "link2": 0.5})
    np.testing.assert_allclose(references["link1"], [0.0, 0.1])
    np.testing.assert_allclose(references["link2"], [0.3, 0.4])
    same = explicit_references({"link1": [1.0, 1.0], "link2": [0.0, 0.0]}, 0.0)
    np.testing.assert_array_equal(same["link2"], [0.0, 0.0])
    one_speed = explicit_references({"link1": [-5.0, 0.0]}, 0.25)
    np.testing.assert_allclose(one_speed["link1"], [-0.25, 0.0])


@pytest.mark.parametrize("directions, magnitudes, message", [
    ({"link1": [0, 0]}, {"link1": 0.1}, r"directions\['link1'\]: zero vector with magnitude 0.1"),
    ({"link1": [0, 1]}, {}, r"directions\['link1'\]: no magnitude"),
    ({"link1": [0, 1]}, {"link1": 0.1, "link2": 0.1}, r"magnitudes\['link2'\]: no direction"),
    ({"link1": [0, 1]}, {"link1": -0.1}, r"magnitudes\['link1'\]: must be finite and >= 0"),
    ({"link1": [0, np.nan]}, 0.1, r"directions\['link1'\]: expected a finite vector"),
    ({"link1": "up"}, 0.1, r"directions\['link1'\]"),
])
def test_bad_explicit_references_raise_invalid_scenario(directions, magnitudes, message) -> None:
    with pytest.raises(InvalidScenario, match=message):
        explicit_references(directions, magnitudes)


def test_the_law_equals_point_by_point_proximities():
    """``ReferenceLaw`` measures every control point against an obstacle in one array pass
    (``point_proximities``); it gives the law's sum point by point (``point_proximity``), on
    balls, capsules, a point cloud and a point on an obstacle's core (the fallback normal)."""
    from qpredund.geometry.pointcloud import PointCloud
    from qpredund.robots import load_robot

    rng = np.random.default_rng(7)
    robot = load_robot({"kind": "panda", "name": "panda"})
    for k in range(40):
        q = rng.uniform(-1.5, 1.5, robot.dof)
        positions = robot.point_positions(q)
        on_core = np.array(positions[robot.control_points[1]])
        obstacles = [Sphere(rng.uniform(-0.6, 0.6, 3), 0.1, id="ball"),
                     Capsule(on_core - 0.1, on_core + 0.1, 0.02, id="through a point"),
                     Sphere(on_core, 0.05, id="centred on a point"),
                     PointCloud(rng.uniform(-0.6, 0.6, (50, 3)), 0.01, id="cloud")][:1 + k % 4]
        law = ReferenceLaw(d_influence=1.0, d_safe=0.05, v_max=0.05,
                           profile=("linear", "smoothstep")[k % 2],
                           point_speed_limits={robot.control_points[0]: 0.02})
        computed = law(robot, q, obstacles)
        assert list(computed) == [p for p in positions if p != robot.ee_point]
        for point, velocity in computed.items():
            limit = law.speed_limit(point)
            expected = np.zeros(3)
            for obstacle in obstacles:
                proximity = point_proximity(positions[point], obstacle)
                expected += limit * law.speed_fraction(proximity.distance) * proximity.normal
            speed = float(np.linalg.norm(expected))
            expected = expected * (limit / speed) if speed > limit else expected
            np.testing.assert_allclose(velocity, expected, rtol=0, atol=1e-15)
