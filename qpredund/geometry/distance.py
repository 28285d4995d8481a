"""Exact distances from link segments (and points) to obstacles, in 2-D or 3-D.

A link segment is ``x(s) = start + s (end - start)``, ``s`` in [0, 1]; an obstacle is every point
within ``r`` of its core segment ``y(t) = a + t (b - a)`` (a point when ``a = b``). With the closest
pair ``(x(s*), y(t*))`` of the two segments, the obstacle's *signed distance* (m) is

    d = |x(s*) - y(t*)| - r - link_radius                 (negative: penetration depth)

and the unit *normal* points from the obstacle towards the link, ``n = (x* - y*) / |x* - y*|``:
moving the link point along ``n`` increases ``d`` at unit rate, so ``n^T J qd`` is the rate of change
of the clearance (m/s) for the point's Jacobian ``J``. The nearest obstacle point is ``y* + r n``.

The closest pair is exact (Ericson, *Real-Time Collision Detection*, 5.1.9): the unconstrained
minimiser of ``|x(s) - y(t)|^2`` clamped to the unit square, with the parallel case (``a e - b^2``
vanishing) solved by fixing ``s = 0`` and clamping, and point cases by projection.

A :class:`~qpredund.geometry.pointcloud.PointCloud` is measured as the ball about its point nearest
the segment (``nearest_core``), so it gives exactly the proximity of that sphere.

Degenerate normal: when the two cores meet (``|x* - y*|`` below ``DEGENERATE_DISTANCE``) the
normal is chosen perpendicular to the link segment (and, in 3-D, to the obstacle's axis when they
are not parallel); its sign is deterministic but arbitrary. A point link on a point core uses the
last axis (``+y`` planar, ``+z`` spatial).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray
from ..errors import InvalidScenario
from .obstacles import Obstacle, PointCloud

if TYPE_CHECKING:
    from ..robots.base import Robot

#: Below this core-to-core distance (m) the direction between them is undefined (see above).
DEGENERATE_DISTANCE = 1e-12
#: Relative size of ``|d1 x d2|`` (vs ``|d1| |d2|``) below which a link and a branch axis count as
#: parallel when choosing the fallback normal.
PARALLEL_TOLERANCE = 1e-12


@dataclass(frozen=True, eq=False)
class Proximity:
    """Where a link segment is nearest an obstacle.

    Attributes:
        distance: signed clearance, m (negative = penetration depth).
        point_on_link: the closest point on the link segment (its axis), world frame, m.
        point_on_obstacle: the nearest point of the obstacle's surface, world frame, m.
        normal: unit vector from the obstacle towards ``point_on_link``.
        segment_param: ``s`` in [0, 1], ``point_on_link = start + s (end - start)``.
    """

    distance: float
    point_on_link: FloatArray
    point_on_obstacle: FloatArray
    normal: FloatArray
    segment_param: float


@dataclass(frozen=True, eq=False)
class Clearance:
    """The proximity of one link segment of a robot to one obstacle."""

    segment: str
    obstacle: Obstacle
    proximity: Proximity

    @property
    def obstacle_id(self) -> str:
        return self.obstacle.id

    @property
    def distance(self) -> float:
        """Signed clearance, m."""
        return self.proximity.distance

    @property
    def in_contact(self) -> bool:
        """The link touches or penetrates the obstacle (``distance <= 0``)."""
        return self.proximity.distance <= 0.0


def _clamp01(value: float) -> float:
    return min(1.0, max(0.0, value))


def closest_point_on_segment(point: FloatArray, a: FloatArray,
                             b: FloatArray) -> tuple[FloatArray, float]:
    """Closest point of segment ``a``-``b`` to ``point`` and its parameter ``t`` in [0, 1]."""
    direction = b - a
    length_sq = float(direction @ direction)
    if length_sq == 0.0:
        return a.copy(), 0.0
    t = _clamp01(float((point - a) @ direction) / length_sq)
    return a + t * direction, t


def closest_points_between_segments(p1: FloatArray, q1: FloatArray, p2: FloatArray,
                                    q2: FloatArray) -> tuple[float, float]:
    """Parameters ``(s, t)`` of a closest pair ``p1 + s (q1 - p1)``, ``p2 + t (q2 - p2)``.

    The minimum of ``|r + s d1 - t d2|^2`` over the unit square lies at the interior critical point
    (when the segments are not parallel and it falls inside) or on the square's boundary, where
    each of the four edges is an endpoint-to-segment projection. Every candidate is a real pair of
    points, so taking the nearest is exact also for parallel and nearly parallel segments, where
    the critical point is ill-conditioned.
    """
    d1 = q1 - p1
    d2 = q2 - p2
    r = p1 - p2
    a = float(d1 @ d1)
    e = float(d2 @ d2)
    b = float(d1 @ d2)
    f = float(d2 @ r)
    if a == 0.0:
        # A point (the reference law's control points): its projection onto the other segment,
        # the first of the candidates below and never beaten by them, without their cost.
        return 0.0, (_clamp01(f / e) if e > 0.0 else 0.0)
    c = float(d1 @ r)
    candidates = [
        (0.0, _clamp01(f / e) if e > 0.0 else 0.0),
        (1.0, _clamp01((f + b) / e) if e > 0.0 else 0.0),
        (_clamp01(-c / a) if a > 0.0 else 0.0, 0.0),
        (_clamp01((b - c) / a) if a > 0.0 else 0.0, 1.0),
    ]
    # Interior point of the two lines through cross products: a e - b^2 cancels catastrophically
    # for nearly parallel segments, |d1 x d2|^2 does not.
    w = -r
    if d1.size == 2:
        normal = d1[0] * d2[1] - d1[1] * d2[0]
        denominator = normal * normal
        s_num = (w[0] * d2[1] - w[1] * d2[0]) * normal
        t_num = (w[0] * d1[1] - w[1] * d1[0]) * normal
    else:
        normal_vector = _cross(d1, d2)
        denominator = float(normal_vector @ normal_vector)
        s_num = float(_cross(w, d2) @ normal_vector)
        t_num = float(_cross(w, d1) @ normal_vector)
    if denominator > 0.0:
        s, t = s_num / denominator, t_num / denominator
        if 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0:
            candidates.insert(0, (float(s), float(t)))
    def gap(pair: tuple[float, float]) -> float:
        offset = r + pair[0] * d1 - pair[1] * d2
        return float(offset @ offset)
    return min(candidates, key=gap)


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    """``u x v`` of two 3-vectors: numpy's products and differences (the same bits), without the
    ~80 us of ``np.cross``'s axis handling, which dominated a distance query."""
    u0, u1, u2 = u
    v0, v1, v2 = v
    return np.array([u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0])


def _perpendicular(direction: FloatArray) -> FloatArray:
    """A unit vector perpendicular to non-zero ``direction`` (2-D: rotated +90 degrees)."""
    if direction.size == 2:
        normal = np.array([-direction[1], direction[0]])
    else:
        axis = np.zeros(3)
        axis[int(np.argmin(np.abs(direction)))] = 1.0
        normal = np.cross(direction, axis)
    return normal / np.linalg.norm(normal)


def _fallback_normal(link_direction: FloatArray, axis_direction: FloatArray) -> FloatArray:
    """The normal when the link and the obstacle's core meet (module docstring)."""
    link_norm = float(np.linalg.norm(link_direction))
    axis_norm = float(np.linalg.norm(axis_direction))
    # A direction shorter than DEGENERATE_DISTANCE is no direction: normalising it loses precision.
    if link_direction.size == 3 and link_norm > DEGENERATE_DISTANCE and axis_norm > DEGENERATE_DISTANCE:
        cross = np.cross(link_direction, axis_direction)
        cross_norm = float(np.linalg.norm(cross))
        if cross_norm > PARALLEL_TOLERANCE * link_norm * axis_norm:
            return cross / cross_norm
    if link_norm > DEGENERATE_DISTANCE:
        return _perpendicular(link_direction)
    if axis_norm > DEGENERATE_DISTANCE:
        return _perpendicular(axis_direction)
    normal = np.zeros(link_direction.size)
    normal[-1] = 1.0
    return normal


def segment_proximity(start: ArrayLike, end: ArrayLike, obstacle: Obstacle,
                      link_radius: float = 0.0) -> Proximity:
    """Exact signed distance, closest points and normal of segment ``start``-``end`` to ``obstacle``.

    ``link_radius`` (m) treats the link as a capsule about its segment: it is subtracted from the
    distance; ``point_on_link`` stays on the segment (the point whose Jacobian moves it).
    """
    start = np.asarray(start, dtype=np.float64)
    end = np.asarray(end, dtype=np.float64)
    if start.shape != (obstacle.dim,) or end.shape != (obstacle.dim,):
        raise InvalidScenario(
            f"obstacle {obstacle.id!r}: is {obstacle.dim}-D but the link segment has shape "
            f"{start.shape} -> {end.shape}")
    if isinstance(obstacle, PointCloud):   # its nearest ball
        a = b = obstacle.nearest_core(start, end)
    else:
        a, b = obstacle.core()
    s, t = closest_points_between_segments(start, end, a, b)
    on_link = start + s * (end - start)
    on_core = a + t * (b - a)
    offset = on_link - on_core
    core_distance = float(np.linalg.norm(offset))
    if core_distance > DEGENERATE_DISTANCE:
        normal = offset / core_distance
    else:
        normal = _fallback_normal(end - start, b - a)
    return Proximity(distance=core_distance - obstacle.radius - float(link_radius),
                     point_on_link=on_link, point_on_obstacle=on_core + obstacle.radius * normal,
                     normal=normal, segment_param=s)


def point_proximity(point: ArrayLike, obstacle: Obstacle) -> Proximity:
    """Exact signed distance of ``point`` to ``obstacle`` (a zero-length link; ``segment_param`` 0)."""
    return segment_proximity(point, point, obstacle)


def point_proximities(points: FloatArray, obstacle: Obstacle) -> tuple[FloatArray, FloatArray]:
    """Signed distances ``(k,)`` (m) and unit normals ``(k, dim)`` of ``k`` points (rows of
    ``points``, m) to ``obstacle``: :func:`point_proximity` for all of them in a few array
    operations (the reference law's control points: one call per obstacle, not per point).

    The same projection onto the obstacle's core, ``t = clamp((p - a).(b - a) / |b - a|^2)``;
    a point cloud (its nearest ball differs per point) and a point on the core (the fallback
    normal) go through :func:`point_proximity`.
    """
    if isinstance(obstacle, PointCloud):
        rows = [point_proximity(p, obstacle) for p in points]
        return (np.array([r.distance for r in rows]), np.array([r.normal for r in rows]))
    a, b = obstacle.core()
    direction = b - a
    length_sq = float(direction @ direction)
    if length_sq > 0.0:
        t = np.clip(((points - a) @ direction) / length_sq, 0.0, 1.0)
        offset = points - (a + t[:, None] * direction)
    else:
        offset = points - a
    core_distance = np.sqrt(np.einsum("ij,ij->i", offset, offset))
    degenerate = core_distance <= DEGENERATE_DISTANCE
    normal = offset / np.where(degenerate, 1.0, core_distance)[:, None]
    for index in np.flatnonzero(degenerate):
        normal[index] = point_proximity(points[index], obstacle).normal
    return core_distance - obstacle.radius, normal


def check_dimensions(obstacles: Sequence[Obstacle], workspace_dim: int, owner: str) -> None:
    """Every obstacle is ``workspace_dim``-D, or raise InvalidScenario naming it and ``owner``."""
    for index, obstacle in enumerate(obstacles):
        if obstacle.dim != workspace_dim:
            raise InvalidScenario(
                f"obstacles[{index}] ({obstacle.id!r}): is {obstacle.dim}-D but {owner} works "
                f"in {workspace_dim}-D")


def segment_radius(robot: Robot, name: str, link_radius: float,
                   link_radii: Mapping[str, float] | None) -> float:
    """The capsule radius (m) of segment ``name``: ``link_radii[name]``, else the robot's own radius
    for it (``robot.link_radii``, fitted to its collision geometry), else ``link_radius``."""
    if link_radii and name in link_radii:
        return float(link_radii[name])
    return float(getattr(robot, "link_radii", {}).get(name, link_radius))


def clearances(robot: Robot, q: ArrayLike, obstacles: Iterable[Obstacle],
               link_radius: float = 0.0,
               link_radii: Mapping[str, float] | None = None) -> list[Clearance]:
    """:class:`Clearance` of every link segment of ``robot`` at ``q`` (rad) to every obstacle.

    Ordered segment by segment (``robot.segments`` order), then obstacle by obstacle. A segment's
    capsule radius (m) is :func:`segment_radius`. A robot loaded with
    its collision geometry (``has_collision_geometry``) answers with exact distances of that
    geometry instead, the radius inflating it (:mod:`qpredund.robots.collision_bodies`).

    Raises:
        InvalidScenario: an obstacle whose dimension is not the robot's ``workspace_dim``, or a
            ``link_radii`` name that is not one of the robot's segments.
    """
    obstacles = tuple(obstacles)
    check_dimensions(obstacles, robot.workspace_dim, f"robot {robot.name!r}")
    segments = robot.segments(q)
    radii = link_radii or {}
    if radii:
        unknown = sorted(set(radii) - {name for name, _, _ in segments})
        if unknown:
            raise InvalidScenario(
                f"link_radii.{unknown[0]}: not a link segment of robot {robot.name!r} "
                f"(segments: {', '.join(name for name, _, _ in segments)})")
    if getattr(robot, "has_collision_geometry", False):   # exact, from the URDF's geometry
        return robot.exact_clearances(q, obstacles, link_radius, radii)  # type: ignore[attr-defined]
    return [Clearance(name, obstacle, segment_proximity(
                start, end, obstacle, segment_radius(robot, name, link_radius, radii)))
            for name, start, end in segments for obstacle in obstacles]

