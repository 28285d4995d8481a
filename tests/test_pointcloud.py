"""Point-cloud obstacles (issue 16, item 3): the same rows as spheres, and clear errors."""

from __future__ import annotations

import numpy as np
import pytest

from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.errors import InvalidRequest, InvalidScenario
from qpredund.geometry import MAX_CLOUD_POINTS, Circle, PointCloud, Sphere, clearances
from qpredund.geometry.distance import segment_proximity
from qpredund.limits import ConstraintOptions
from qpredund.references import ReferenceLaw
from qpredund.scenario import load_scenario
from qpredund.wire import obstacle_to_proto, obstacles_from_proto

from step_helpers import constrained_problem


@pytest.fixture(scope="module")
def harvest():
    return load_scenario("harvest_panda")


def _same(a, b):
    assert a.distance == b.distance
    for name in ("point_on_link", "point_on_obstacle", "normal"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.segment_param == b.segment_param


@pytest.mark.parametrize("dim", [2, 3])
def test_nearest_ball_is_exact(dim):
    rng = np.random.default_rng(dim)
    points = rng.uniform(-1.0, 1.0, (3000, dim))
    cloud = PointCloud(points, 0.02, id="cloud")
    ball = Sphere if dim == 3 else Circle
    for _ in range(60):
        start = rng.uniform(-1.5, 1.5, dim)
        end = start + rng.normal(0.0, 0.4, dim) * rng.integers(0, 2)   # some are points
        got = segment_proximity(start, end, cloud, 0.05)
        direction = end - start
        t = np.clip((points - start) @ direction / max(direction @ direction, 1e-300), 0, 1)
        nearest = int(np.argmin(np.linalg.norm(points - start - t[:, None] * direction, axis=1)))
        _same(got, segment_proximity(start, end, ball(points[nearest], 0.02), 0.05))


def test_points_and_spheres_give_the_same_rows(harvest):
    """Each segment's cloud row is the row of the sphere nearest that segment; a one-point cloud
    is a sphere (every row and every reference)."""
    robot, q = harvest.robot, harvest.q0
    rng = np.random.default_rng(7)
    hand = robot.point_positions(q)["panda_link8"]
    points = hand + rng.uniform(-0.15, 0.15, (150, 3))
    points = points[np.linalg.norm(points - hand, axis=1) > 0.09]     # clear of the hand
    cloud = PointCloud(points, 0.01, id="leaves")
    spheres = [Sphere(p, 0.01, id=f"s{k}") for k, p in enumerate(points)]
    options = ConstraintOptions(collision=True, influence_distance=0.3, link_radius=0.0)

    def constrained(obstacles):   # the scenario's box (no reference), the rows of the options
        return constrained_problem(harvest, q, np.zeros(3), options, obstacles=obstacles,
                                   references={})

    with_cloud = constrained([cloud])
    with_spheres = constrained(spheres)
    rows_spheres = dict(zip(with_spheres.inequality_labels,
                            zip(with_spheres.inequality_matrix, with_spheres.inequality_bound)))
    found = clearances(robot, q, spheres)
    compared = 0
    for label, row, bound in zip(with_cloud.inequality_labels, with_cloud.inequality_matrix,
                                 with_cloud.inequality_bound):
        if not label.startswith("damper:"):
            continue
        segment = label[len("damper:"):].split("/")[0]
        mine = [c for c in found if c.segment == segment]
        nearest = min(range(len(mine)), key=lambda k: mine[k].distance)
        twin_row, twin_bound = rows_spheres[f"damper:{segment}/s{nearest}"]
        np.testing.assert_array_equal(row, twin_row)
        assert bound == twin_bound
        compared += np.isfinite(bound)
    assert compared >= 2, "too few active rows: the test would test little"

    one = PointCloud(points[:1], 0.01, id="x")
    sphere = Sphere(points[0], 0.01, id="x")
    a = constrained([one])
    b = constrained([sphere])
    np.testing.assert_array_equal(a.inequality_matrix, b.inequality_matrix)
    np.testing.assert_array_equal(a.inequality_bound, b.inequality_bound)
    assert a.inequality_labels == b.inequality_labels
    law = ReferenceLaw(0.3, 0.05, 0.3, "smoothstep")
    for point, velocity in law(robot, q, [one]).items():
        np.testing.assert_array_equal(velocity, law(robot, q, [sphere])[point])


def test_wire_round_trip_and_label():
    cloud = PointCloud([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]], 0.02, id="leaf", flexible=True,
                       max_impact_speed=0.05, label="leaf")
    (back,) = obstacles_from_proto([obstacle_to_proto(cloud)])
    assert isinstance(back, PointCloud) and back.label == "leaf" and back.flexible
    np.testing.assert_array_equal(back.points, cloud.points)
    message = pb.Obstacle(id="p")
    message.point_cloud.points[:] = [0.0, 1.0, 2.0, 3.0]
    message.point_cloud.dim = 2
    (planar,) = obstacles_from_proto([message])
    assert planar.dim == 2 and planar.size == 2


def _cloud_message(values, dim=0, radius=0.01):
    message = pb.Obstacle(id="cloud")
    message.point_cloud.points[:] = list(values)
    message.point_cloud.dim = dim
    message.point_cloud.radius = radius
    return message


@pytest.mark.parametrize("values, dim, radius, words", [
    ([], 0, 0.01, "points: empty"),
    ([0.0, 0.0, float("nan"), 1.0, 1.0, 1.0], 0, 0.01, "non-finite coordinate in point 0"),
    ([0.0] * 3 * (MAX_CLOUD_POINTS + 1), 0, 0.01, f"exceed the limit of {MAX_CLOUD_POINTS}"),
    ([0.0] * 4, 0, 0.01, "not a whole number of 3-D points"),
    ([0.0] * 4, 4, 0.01, "point_cloud 'cloud'.dim"),
    ([0.0] * 3, 0, -1.0, "point_cloud 'cloud'.radius"),
])
def test_bad_clouds_are_named(values, dim, radius, words):
    with pytest.raises(InvalidRequest) as caught:
        obstacles_from_proto([_cloud_message(values, dim, radius)])
    message = str(caught.value)
    assert message.startswith("obstacles[0] ('cloud'): point_cloud 'cloud'.") and words in message


def test_rigid_cloud_has_no_impact_speed():
    with pytest.raises(InvalidScenario, match="max_impact_speed"):
        PointCloud([[0.0, 0.0, 0.0]], 0.01, max_impact_speed=0.1)


def test_core_points_of_every_obstacle_kind_bound_its_volume():
    """Figures, the viewer's camera and labels bound obstacles by ``core_points`` +- radius: a
    point cloud gives its points (it has no core segment), the others their core's ends."""
    from dataclasses import replace

    from qpredund.experiments.figures import _bounds
    from qpredund.geometry import Capsule
    from qpredund.geometry.obstacles import core_points

    cloud = PointCloud(np.array([[0.5, 0.1, 0.2], [0.9, -0.4, 0.3]]), 0.05, id="leaves")
    assert [p.tolist() for p in core_points(cloud)] == [[0.5, 0.1, 0.2], [0.9, -0.4, 0.3]]
    sphere = Sphere([0.1, 0.2, 0.3], 0.1)
    assert [p.tolist() for p in core_points(sphere)] == [[0.1, 0.2, 0.3]] * 2
    capsule = Capsule([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], 0.02)
    assert [p.tolist() for p in core_points(capsule)] == [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    # the x-z figure of a spatial scene with a cloud: its far point (x = 0.9 + 0.05) is inside
    scenario = replace(load_scenario("harvest_panda"), obstacles=(cloud,))
    low, high = _bounds([], scenario, margin=0.0)
    assert high[0] >= 0.95 - 1e-12
