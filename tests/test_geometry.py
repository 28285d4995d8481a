"""Obstacles and exact segment distances: hand cases, random cases against brute force, degeneracies."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import minimize_scalar

from qpredund.errors import InvalidScenario
from qpredund.geometry import (Capsule, Circle, Sphere, clearances, closest_point_on_segment,
                               closest_points_between_segments, point_proximity, segment_proximity)
from qpredund.robots import PlanarArm, panda_arm

THETA0 = np.array([np.pi, -np.pi / 2, 0.0])
coordinate = st.floats(-3.0, 3.0, allow_nan=False, allow_infinity=False)


def points(dim: int) -> st.SearchStrategy[np.ndarray]:
    return st.lists(coordinate, min_size=dim, max_size=dim).map(np.array)


def segment_pairs() -> st.SearchStrategy[tuple[np.ndarray, ...]]:
    return st.sampled_from([2, 3]).flatmap(lambda dim: st.tuples(*(points(dim) for _ in range(4))))


def check_proximity_is_consistent(proximity, start, end, obstacle, core_distance: float) -> None:
    np.testing.assert_allclose(np.linalg.norm(proximity.normal), 1.0, rtol=1e-12)
    assert 0.0 <= proximity.segment_param <= 1.0
    np.testing.assert_allclose(proximity.point_on_link,
                               start + proximity.segment_param * (end - start), atol=1e-12)
    np.testing.assert_allclose(proximity.distance, core_distance - obstacle.radius, atol=1e-9)
    gap = proximity.point_on_link - proximity.point_on_obstacle
    np.testing.assert_allclose(gap, proximity.distance * proximity.normal, atol=1e-9)


# -- hand cases -------------------------------------------------------------------------------------

def test_circle_beside_a_segment() -> None:
    proximity = segment_proximity([0.0, 0.0], [2.0, 0.0], Circle([1.0, 1.0], 0.25, "fruit"))
    assert proximity.distance == pytest.approx(0.75)
    np.testing.assert_allclose(proximity.point_on_link, [1.0, 0.0])
    np.testing.assert_allclose(proximity.point_on_obstacle, [1.0, 0.75])
    np.testing.assert_allclose(proximity.normal, [0.0, -1.0])
    assert proximity.segment_param == pytest.approx(0.5)


def test_sphere_beyond_the_segment_end_and_penetration() -> None:
    proximity = segment_proximity([0, 0, 0], [1, 0, 0], Sphere([3, 0, 0], 0.5))
    assert proximity.distance == pytest.approx(1.5)
    assert proximity.segment_param == 1.0
    np.testing.assert_allclose(proximity.normal, [-1, 0, 0])
    inside = segment_proximity([0, 0, 0], [1, 0, 0], Sphere([0.5, 0.1, 0], 0.5))
    assert inside.distance == pytest.approx(-0.4)
    np.testing.assert_allclose(inside.normal, [0, -1, 0])
    np.testing.assert_allclose(inside.point_on_obstacle, [0.5, -0.4, 0])


def test_crossing_capsule_in_3d_uses_the_common_perpendicular() -> None:
    proximity = segment_proximity([-1, 0, 0.3], [1, 0, 0.3], Capsule([0, -1, 0], [0, 1, 0], 0.1))
    assert proximity.distance == pytest.approx(0.2)
    np.testing.assert_allclose(proximity.normal, [0, 0, 1])
    touching = segment_proximity([-1, 0, 0], [1, 0, 0], Capsule([0, -1, 0], [0, 1, 0], 0.1))
    assert touching.distance == pytest.approx(-0.1)
    np.testing.assert_allclose(np.abs(touching.normal), [0, 0, 1])  # perpendicular to both


def test_parallel_segments_overlapping_and_apart() -> None:
    overlapping = segment_proximity([0, 0], [2, 0], Capsule([1, 1], [3, 1], 0.2))
    assert overlapping.distance == pytest.approx(0.8)
    np.testing.assert_allclose(overlapping.normal, [0, -1], atol=1e-15)
    assert 0.5 <= overlapping.segment_param <= 1.0  # any point of the overlap x in [1, 2]
    apart = segment_proximity([0, 0, 0], [1, 0, 0], Capsule([3, 1, 0], [2, 1, 0], 0.0))
    assert apart.distance == pytest.approx(np.hypot(1.0, 1.0))
    assert apart.segment_param == 1.0
    antiparallel_collinear = segment_proximity([0, 0], [1, 0], Capsule([4, 0], [2, 0], 0.5))
    assert antiparallel_collinear.distance == pytest.approx(0.5)
    np.testing.assert_allclose(antiparallel_collinear.normal, [-1, 0])


def test_degenerate_normals_are_unit_and_perpendicular_to_the_link() -> None:
    centred = segment_proximity([0, 0], [2, 0], Circle([1, 0], 0.3))
    assert centred.distance == pytest.approx(-0.3)
    np.testing.assert_allclose(centred.normal, [0, 1])
    collinear_overlap = segment_proximity([0, 0, 0], [2, 0, 0], Capsule([1, 0, 0], [3, 0, 0], 0.1))
    assert collinear_overlap.distance == pytest.approx(-0.1)
    assert collinear_overlap.normal @ np.array([1, 0, 0]) == pytest.approx(0.0)
    point_on_point = point_proximity([1, 1, 1], Sphere([1, 1, 1], 0.2))
    np.testing.assert_allclose(point_on_point.normal, [0, 0, 1])
    point_on_axis = point_proximity([0.5, 0], Capsule([0, 0], [1, 0], 0.2))
    np.testing.assert_allclose(point_on_axis.normal, [0, 1])
    assert point_on_axis.distance == pytest.approx(-0.2)


def test_link_radius_is_subtracted() -> None:
    bare = segment_proximity([0, 0], [2, 0], Circle([1, 1], 0.25))
    thick = segment_proximity([0, 0], [2, 0], Circle([1, 1], 0.25), link_radius=0.1)
    assert thick.distance == pytest.approx(bare.distance - 0.1)
    np.testing.assert_allclose(thick.point_on_link, bare.point_on_link)


# -- random cases against brute force ---------------------------------------------------------------

@settings(max_examples=150, deadline=None)
@given(st.sampled_from([2, 3]).flatmap(lambda dim: st.tuples(points(dim), points(dim), points(dim))))
def test_closest_point_on_segment_beats_sampling(case) -> None:
    point, a, b = case
    closest, t = closest_point_on_segment(point, a, b)
    np.testing.assert_allclose(closest, a + t * (b - a), atol=1e-12)
    samples = a + np.linspace(0.0, 1.0, 2001)[:, None] * (b - a)
    sampled = np.linalg.norm(samples - point, axis=1).min()
    exact = np.linalg.norm(closest - point)
    assert exact <= sampled + 1e-12
    assert sampled - exact <= np.linalg.norm(b - a) / 2000 + 1e-12


@settings(max_examples=150, deadline=None)
@given(segment_pairs())
def test_segment_segment_distance_is_the_true_minimum(case) -> None:
    p1, q1, p2, q2 = case
    s, t = closest_points_between_segments(p1, q1, p2, q2)
    assert 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0
    exact = np.linalg.norm(p1 + s * (q1 - p1) - (p2 + t * (q2 - p2)))

    # Independent reference: the distance from x(s) to segment 2 is convex in s; minimise it finely.
    def to_second(u: float) -> float:
        x = p1 + u * (q1 - p1)
        return float(np.linalg.norm(x - closest_point_on_segment(x, p2, q2)[0]))

    reference = minimize_scalar(to_second, bounds=(0.0, 1.0), method="bounded",
                                options={"xatol": 1e-12}).fun
    reference = min(reference, to_second(0.0), to_second(1.0))
    assert exact <= reference + 1e-9
    assert reference - exact <= 1e-7 * (1.0 + np.linalg.norm(q1 - p1))

    # Brute-force sampling of both segments never finds a closer pair.
    grid = np.linspace(0.0, 1.0, 201)
    xs = p1 + grid[:, None] * (q1 - p1)
    ys = p2 + grid[:, None] * (q2 - p2)
    sampled = np.linalg.norm(xs[:, None, :] - ys[None, :, :], axis=2).min()
    assert exact <= sampled + 1e-12
    assert sampled - exact <= (np.linalg.norm(q1 - p1) + np.linalg.norm(q2 - p2)) / 200 + 1e-12


@settings(max_examples=100, deadline=None)
@given(segment_pairs(), st.floats(0.0, 1.0), st.booleans())
def test_proximity_to_obstacles_is_consistent(case, radius: float, as_capsule: bool) -> None:
    start, end, a, b = case
    if as_capsule:
        obstacle = Capsule(a, b, radius, "branch")
    else:
        obstacle = (Circle if a.size == 2 else Sphere)(a, radius, "fruit")
        b = a
    proximity = segment_proximity(start, end, obstacle)
    s, t = closest_points_between_segments(start, end, a, b)
    core_distance = np.linalg.norm(start + s * (end - start) - (a + t * (b - a)))
    check_proximity_is_consistent(proximity, start, end, obstacle, core_distance)
    # No sampled link point is closer to the obstacle than the reported distance.
    samples = start + np.linspace(0, 1, 401)[:, None] * (end - start)
    sampled = min(np.linalg.norm(x - closest_point_on_segment(x, a, b)[0]) for x in samples)
    assert proximity.distance <= sampled - radius + 1e-12


@settings(max_examples=60, deadline=None)
@given(st.sampled_from([2, 3]).flatmap(lambda dim: st.tuples(points(dim), points(dim))),
       st.floats(-2.0, 3.0), st.floats(0.0, 2.0), st.floats(0.05, 2.0))
def test_parallel_and_collinear_segments(case, shift: float, offset: float, length: float) -> None:
    start, end = case
    direction = end - start
    if np.linalg.norm(direction) < 1e-3:
        direction = np.eye(start.size)[0]
    unit = direction / np.linalg.norm(direction)
    side = np.zeros_like(unit)
    side[int(np.argmin(np.abs(unit)))] = 1.0
    side -= (side @ unit) * unit
    side /= np.linalg.norm(side)
    a = start + shift * unit + offset * side
    b = a + length * unit
    s, t = closest_points_between_segments(start, start + direction, a, b)
    exact = np.linalg.norm(start + s * direction - (a + t * (b - a)))
    along = np.linalg.norm(direction)
    gap = max(0.0, shift - along, -(shift + length))  # axial gap between the two intervals
    assert exact == pytest.approx(np.hypot(gap, offset), abs=1e-9)


# -- obstacles and clearances -----------------------------------------------------------------------

def test_clearances_cover_every_segment_and_obstacle() -> None:
    arm = PlanarArm([1, 1, 1])
    fruit = Circle([-0.5, 1.5], 0.2, "fruit", flexible=True, max_impact_speed=0.05)
    branch = Capsule([-2.0, 0.5], [0.0, 0.5], 0.05, "branch")
    records = clearances(arm, THETA0, [fruit, branch])
    assert [(c.segment, c.obstacle_id) for c in records] == [
        (segment, obstacle) for segment in ("link1", "link2", "link3")
        for obstacle in ("fruit", "branch")]
    by_key = {(c.segment, c.obstacle_id): c for c in records}
    assert by_key["link3", "fruit"].distance == pytest.approx(0.3)
    assert by_key["link2", "branch"].in_contact  # link 2 runs x = -1 through the branch at y = 0.5
    assert not by_key["link1", "branch"].in_contact
    assert by_key["link1", "branch"].distance == pytest.approx(0.45)


def test_clearances_reject_obstacles_of_the_wrong_dimension() -> None:
    with pytest.raises(InvalidScenario, match=r"obstacles\[0\] \('ball'\): is 3-D"):
        clearances(PlanarArm([1, 1]), [0.0, 0.0], [Sphere([0, 0, 1], 0.1, "ball")])
    records = clearances(panda_arm(), np.zeros(7), [Sphere([0.5, 0.0, 0.5], 0.1, "apple")])
    assert len(records) == len(panda_arm().segments(np.zeros(7)))


@pytest.mark.parametrize("make, message", [
    (lambda: Circle([0, 0, 0], 1.0, "c"), r"circle 'c'.center: expected 2 coordinates"),
    (lambda: Sphere([0, 0], 1.0), r"sphere.center: expected 3 coordinates"),
    (lambda: Sphere([0, 0, np.nan], 1.0, "s"), r"sphere 's'.center: non-finite"),
    (lambda: Circle([0, 0], -1.0, "c"), r"circle 'c'.radius: must be finite and >= 0"),
    (lambda: Circle([0, 0], "big", "c"), r"circle 'c'.radius: not a number"),
    (lambda: Capsule([0, 0], [0, 0, 1], 0.1, "b"), r"capsule 'b': a has 2 coordinates but b has 3"),
    (lambda: Capsule([0, 0], [1, 0], 0.1, "b", max_impact_speed=0.2),
     r"capsule 'b'.max_impact_speed: 0.2 m/s on a rigid obstacle"),
    (lambda: Capsule([0, 0], [1, 0], 0.1, "b", flexible=True, max_impact_speed=-1.0),
     r"capsule 'b'.max_impact_speed: must be finite and >= 0"),
    (lambda: Circle([0, 0], 0.1, "c", flexible="yes"), r"circle 'c'.flexible: expected true or false"),
])
def test_bad_obstacles_raise_invalid_scenario(make, message) -> None:
    with pytest.raises(InvalidScenario, match=message):
        make()


def test_obstacles_are_frozen_values() -> None:
    leaf = Circle([0.5, 0.5], 0.1, "leaf", flexible=True, max_impact_speed=0.1)
    assert leaf.flexible and leaf.max_impact_speed == 0.1 and leaf.dim == 2
    with pytest.raises(AttributeError):
        leaf.radius = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        leaf.center[0] = 1.0


@pytest.mark.parametrize("angle", [1e-3, 1e-7, 1e-9, 0.0])
def test_nearly_parallel_segments_match_the_scalar_minimum(angle: float) -> None:
    p1, q1 = np.array([0.0, 0.0, 0.0]), np.array([2.0, 0.0, 0.0])
    p2 = np.array([0.5, 0.3, 0.1])
    q2 = p2 + 1.5 * np.array([np.cos(angle), np.sin(angle), 0.0])
    s, t = closest_points_between_segments(p1, q1, p2, q2)
    exact = np.linalg.norm(p1 + s * (q1 - p1) - (p2 + t * (q2 - p2)))

    def to_second(u: float) -> float:
        x = p1 + u * (q1 - p1)
        return float(np.linalg.norm(x - closest_point_on_segment(x, p2, q2)[0]))

    reference = minimize_scalar(to_second, bounds=(0, 1), method="bounded",
                                options={"xatol": 1e-12}).fun
    assert exact == pytest.approx(reference, abs=1e-9)
