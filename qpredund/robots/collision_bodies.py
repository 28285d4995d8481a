"""Exact clearances of an arm's collision geometry (the URDF's ``<collision>``) to obstacles, via coal.

Each link segment (see :mod:`qpredund.robots.pinocchio_arm`) owns the collision objects fixed to the
body of the joint it starts at. Meshes are replaced by their convex hulls (coal's ``Qt`` hull;
primitives stay as they are), because coal's signed distance (GJK, and EPA on penetration) is exact
for convex shapes only. An obstacle is a coal sphere (``a = b``) or capsule of its core and radius.

For segment ``k`` and obstacle ``o`` the clearance is the smallest signed distance over the
segment's objects, minus the link's capsule radius if one is given (an inflation margin, m):

    d = min_g dist(g, o) - r_k                                              [m]

with coal's witness points ``p_g`` (on the link) and ``p_o`` (on the obstacle) and the unit normal
from the obstacle to the link, ``n = -coal_normal`` (coal's normal points from the first shape to the
second and satisfies ``p_o - p_g = dist * coal_normal`` in and out of contact). ``n^T J(p_g) qd`` is
then the rate of change of ``d`` to first order, with ``J(p_g)`` the Jacobian of the witness point
fixed to the segment's body: what the damper and impact rows use.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from ..arrays import FloatArray
from ..errors import InvalidScenario
from ..geometry.distance import Clearance, Proximity
from ..geometry.obstacles import Obstacle, PointCloud

#: Below this length (m) an obstacle's core is a point and the obstacle a sphere.
POINT_CORE = 1e-12
#: Points per rim when a cylinder is bounded by a circumscribed polygon (capsule fitting).
RIM_POINTS = 64


def _support_points(shape: coal.CollisionGeometry) -> tuple[FloatArray, float]:
    """Points (k, 3) in the shape's frame and a margin (m): the shape lies within ``margin`` of
    their convex hull (used to bound it by a capsule)."""
    if isinstance(shape, coal.ConvexBase):
        return np.array(shape.points(), dtype=np.float64), 0.0
    if isinstance(shape, coal.Box):
        half = np.array(shape.halfSide, dtype=np.float64)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        return corners * half, 0.0
    if isinstance(shape, coal.Sphere):
        return np.zeros((1, 3)), float(shape.radius)
    if isinstance(shape, coal.Capsule):
        return np.array([[0.0, 0.0, -shape.halfLength], [0.0, 0.0, shape.halfLength]]), float(
            shape.radius)
    if isinstance(shape, coal.Cylinder):
        angles = np.linspace(0.0, 2.0 * np.pi, RIM_POINTS, endpoint=False)
        radius = float(shape.radius) / np.cos(np.pi / RIM_POINTS)   # circumscribed polygon
        rim = np.column_stack([radius * np.cos(angles), radius * np.sin(angles)])
        return np.vstack([np.column_stack([rim, np.full(RIM_POINTS, z)])
                          for z in (-shape.halfLength, shape.halfLength)]), 0.0
    # any other shape: the sphere about its local bounding box
    return np.array([shape.aabb_center], dtype=np.float64), float(shape.aabb_radius)


@dataclass(frozen=True)
class _Body:
    """The collision objects of one segment: shapes and their placements in the joint frame."""

    segment: str
    joint: int
    shapes: tuple[coal.CollisionGeometry, ...]
    placements: tuple[pin.SE3, ...]


def _convex(geometry: coal.CollisionGeometry) -> coal.CollisionGeometry:
    if isinstance(geometry, coal.BVHModelBase):
        geometry.buildConvexHull(True, "Qt")
        return geometry.convex
    return geometry


def obstacle_shape(obstacle: Obstacle) -> tuple[coal.CollisionGeometry, coal.Transform3s]:
    """A coal sphere or capsule (z along ``b - a``) of a 3-D obstacle, and its world placement."""
    if obstacle.dim != 3:
        raise InvalidScenario(f"obstacle {obstacle.id!r}: exact (coal) clearances need 3-D obstacles")
    if isinstance(obstacle, PointCloud):
        raise InvalidScenario(f"obstacle {obstacle.id!r}: exact (coal) clearances take spheres and "
                              f"capsules, not point clouds (use the capsule model of the arm)")
    a, b = (np.asarray(x, dtype=np.float64) for x in obstacle.core())
    axis = b - a
    length = float(np.linalg.norm(axis))
    centre = 0.5 * (a + b)
    if length <= POINT_CORE:
        return coal.Sphere(float(obstacle.radius)), coal.Transform3s(np.eye(3), centre)
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    rotation = np.column_stack([x, np.cross(z, x), z])
    return coal.Capsule(float(obstacle.radius), length), coal.Transform3s(rotation, centre)


class CollisionBodies:
    """The collision geometry of an arm's segments, for exact clearances (module docstring).

    Args:
        geometry_model: the arm's collision ``GeometryModel`` (reduced with the kinematic model when
            joints are locked).
        segment_joints: segment name -> the joint whose body carries it, in segment order.

    Raises:
        InvalidScenario: a collision object on a body that carries no segment (off the chain).
    """

    def __init__(self, geometry_model: pin.GeometryModel,
                 segment_joints: Sequence[tuple[str, int]], owner: str) -> None:
        by_joint: dict[int, list[tuple[coal.CollisionGeometry, pin.SE3]]] = {
            joint: [] for _, joint in segment_joints}
        for obj in geometry_model.geometryObjects:
            joint = int(obj.parentJoint)
            if joint not in by_joint:
                raise InvalidScenario(
                    f"{owner}: collision object {obj.name!r} is on joint {joint}, which carries no "
                    "link segment (exact clearances need a serial chain to the end-effector)")
            by_joint[joint].append((_convex(obj.geometry), pin.SE3(obj.placement)))
        self._bodies = tuple(
            _Body(name, joint, tuple(s for s, _ in by_joint[joint]),
                  tuple(p for _, p in by_joint[joint]))
            for name, joint in segment_joints)
        self._request = coal.DistanceRequest()
        self._request.enable_signed_distance = True

    def fitted_capsules(self) -> dict[str, tuple[FloatArray, FloatArray, float]]:
        """Per segment with collision objects, a capsule ``(a, b, r)`` holding all of them, in the
        body's joint frame (m): the axis along the points' principal direction through their
        centroid, ``r`` their largest distance from that line, and the ends as close together as
        the points allow (a point at axial position ``t`` and distance ``rho`` from the axis needs
        the axis to reach ``t -/+ sqrt(r^2 - rho^2)``)."""
        capsules = {}
        for body in self._bodies:
            if not body.shapes:
                continue
            clouds, margins = [], []
            for shape, placement in zip(body.shapes, body.placements):
                shape_points, shape_margin = _support_points(shape)
                clouds.append(shape_points @ placement.rotation.T + placement.translation)
                margins.append(np.full(len(shape_points), shape_margin))
            points, margin = np.vstack(clouds), np.concatenate(margins)
            centre = points.mean(axis=0)
            spread = points - centre
            axis = np.linalg.svd(spread, full_matrices=False)[2][0] if len(points) > 1 else (
                np.array([0.0, 0.0, 1.0]))
            t = spread @ axis
            rho = np.linalg.norm(spread - np.outer(t, axis), axis=1)
            radius = float(np.max(rho + margin))
            reach = np.sqrt(np.maximum((radius - margin) ** 2 - rho ** 2, 0.0))
            low, high = float(np.min(t + reach)), float(np.max(t - reach))
            if low > high:
                low = high = 0.5 * (low + high)
            capsules[body.segment] = (centre + low * axis, centre + high * axis, radius)
        return capsules

    @property
    def object_counts(self) -> dict[str, int]:
        """Number of collision objects per segment."""
        return {body.segment: len(body.shapes) for body in self._bodies}

    def clearances(self, joint_placements: Sequence[pin.SE3],
                   segments: Sequence[tuple[str, FloatArray, FloatArray]],
                   obstacles: Sequence[Obstacle], link_radius: float,
                   link_radii: Mapping[str, float]) -> list[Clearance]:
        """Clearances segment by segment, then obstacle by obstacle (as ``geometry.clearances``).

        ``joint_placements`` are the world placements ``oMi`` at the current ``q``; ``segments`` the
        arm's ``(name, start, end)`` there (for ``segment_param``). A segment without collision
        objects falls back to its axis (a capsule of its radius about the segment).
        """
        from ..geometry.distance import segment_proximity

        shapes = [obstacle_shape(obstacle) for obstacle in obstacles]
        found = []
        for body, (name, start, end) in zip(self._bodies, segments):
            radius = float(link_radii.get(name, link_radius))
            world = [joint_placements[body.joint] * placement for placement in body.placements]
            transforms = [coal.Transform3s(p.rotation, p.translation) for p in world]
            for obstacle, (shape, placement) in zip(obstacles, shapes):
                if not body.shapes:
                    found.append(Clearance(name, obstacle,
                                           segment_proximity(start, end, obstacle, radius)))
                    continue
                found.append(Clearance(name, obstacle, self._nearest(
                    body, transforms, shape, placement, radius, start, end)))
        return found

    def pair(self, joint_placements: Sequence[pin.SE3], index_a: int, index_b: int
             ) -> tuple[float, FloatArray, FloatArray, FloatArray] | None:
        """``(d, x, y, n)`` between the geometry of segments ``index_a`` and ``index_b`` (min over
        their object pairs): ``x`` on A, ``y`` on B, ``n`` the unit normal from B to A; ``None``
        when either segment has no collision object."""
        a, b = self._bodies[index_a], self._bodies[index_b]
        if not a.shapes or not b.shapes:
            return None
        best = None
        for shape_a, local_a in zip(a.shapes, a.placements):
            world_a = joint_placements[a.joint] * local_a
            transform_a = coal.Transform3s(world_a.rotation, world_a.translation)
            for shape_b, local_b in zip(b.shapes, b.placements):
                world_b = joint_placements[b.joint] * local_b
                result = coal.DistanceResult()
                distance = float(coal.distance(
                    shape_a, transform_a, shape_b,
                    coal.Transform3s(world_b.rotation, world_b.translation), self._request, result))
                if best is None or distance < best[0]:
                    normal = -np.array(result.normal)
                    best = (distance, np.array(result.getNearestPoint1()),
                            np.array(result.getNearestPoint2()), normal / np.linalg.norm(normal))
        return best

    def _nearest(self, body: _Body, transforms: Sequence[coal.Transform3s],
                 shape: coal.CollisionGeometry, placement: coal.Transform3s, radius: float,
                 start: FloatArray, end: FloatArray) -> Proximity:
        best: tuple[float, FloatArray, FloatArray, FloatArray] | None = None
        for link_shape, transform in zip(body.shapes, transforms):
            result = coal.DistanceResult()
            distance = float(coal.distance(link_shape, transform, shape, placement,
                                           self._request, result))
            if best is None or distance < best[0]:
                best = (distance, np.array(result.getNearestPoint1()),
                        np.array(result.getNearestPoint2()), -np.array(result.normal))
        assert best is not None
        distance, on_link, on_obstacle, normal = best
        axis = end - start
        length2 = float(axis @ axis)
        param = 0.0 if length2 == 0.0 else float(np.clip((on_link - start) @ axis / length2, 0, 1))
        return Proximity(distance=distance - radius, point_on_link=on_link,
                         point_on_obstacle=on_obstacle, normal=normal / np.linalg.norm(normal),
                         segment_param=param)
