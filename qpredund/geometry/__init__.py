"""Obstacles and exact link-to-obstacle distances (2-D and 3-D)."""

from __future__ import annotations

from .distance import (
    Clearance,
    Proximity,
    clearances,
    closest_point_on_segment,
    closest_points_between_segments,
    point_proximity,
    segment_proximity,
)
from .obstacles import Capsule, Circle, Obstacle, Sphere
from .pointcloud import MAX_CLOUD_POINTS, PointCloud

__all__ = ["MAX_CLOUD_POINTS", "Capsule", "Circle", "Clearance", "Obstacle", "PointCloud",
           "Proximity", "Sphere", "clearances",
           "closest_point_on_segment", "closest_points_between_segments", "point_proximity",
           "segment_proximity"]
