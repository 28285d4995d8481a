"""Point-cloud obstacles: what a depth camera sees, as the union of balls about its points.

A :class:`PointCloud` is the set of points within ``radius`` (m) of any of its ``N`` points ``c_k``
(``N x dim``, m): the union of ``N`` spheres (circles in 2-D). Its distance to a link segment is the
distance to the *nearest* of those balls, and the rest of the geometry is that ball's::

    k*  = argmin_k  dist(c_k, segment)        d = dist(c_k*, segment) - radius - link_radius

so :func:`~qpredund.geometry.segment_proximity` treats it as a :class:`~qpredund.geometry.Sphere`
of ``radius`` at ``c_k*`` (:meth:`PointCloud.nearest_core`), with the same closest points, normal
and signed distance, bit for bit. A cloud is *one* obstacle: one collision row per link segment
(the nearest point's) and one push in the reference law (the nearest point's), whatever ``N``; a
cloud of one point is exactly a sphere.

The nearest point is exact, from a k-d tree (:class:`scipy.spatial.cKDTree`, built once per cloud):
the point nearest the segment's midpoint ``m`` bounds the answer by its segment distance ``u``, so
every better point lies within ``u + L/2`` of ``m`` (``L`` the segment's length); the segment
distance of each point in that ball (one vectorised pass) gives the minimum, the lowest index on a
tie. A point link (the reference law's control points) is a single tree query.

Rigid or flexible: a cloud carries one ``flexible`` flag and ``max_impact_speed``, like every
obstacle, and a ``label`` (what perception calls it: ``"branch"``, ``"leaf"``). A perception that
segments its cloud sends one cloud per label, leaves flexible and branches rigid.

Limits (each an :class:`~qpredund.errors.InvalidScenario` naming the field): at least one point, at
most :data:`MAX_CLOUD_POINTS`, every coordinate finite, ``radius`` finite and ``>= 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray
from ..errors import InvalidScenario
from .common import check_common, obstacle_label

#: Most points in one cloud: a depth image downsampled to a 1 cm voxel grid over a canopy holds
#: 1e3-1e4; more is an unfiltered image (~3e5 points) that should be downsampled before sending.
MAX_CLOUD_POINTS = 100_000


@dataclass(frozen=True, eq=False)
class PointCloud:
    """The union of balls of ``radius`` (m) about ``points`` (N, 2 or 3), m (module docstring)."""

    points: FloatArray
    radius: float
    id: str = ""
    flexible: bool = False
    max_impact_speed: float = 0.0
    label: str = ""
    _tree: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        from scipy.spatial import cKDTree

        name = obstacle_label("point_cloud", self.id)
        try:
            points = np.array(self.points, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidScenario(f"{name}.points: not numeric points ({exc})") from None
        if points.ndim != 2 or points.shape[1] not in (2, 3):
            raise InvalidScenario(f"{name}.points: expected an (N, 2) or (N, 3) array, got shape "
                                  f"{points.shape}")
        if points.shape[0] == 0:
            raise InvalidScenario(f"{name}.points: empty (a cloud needs at least one point; "
                                  "send no obstacle instead)")
        if points.shape[0] > MAX_CLOUD_POINTS:
            raise InvalidScenario(f"{name}.points: {points.shape[0]} points exceed the limit of "
                                  f"{MAX_CLOUD_POINTS} (downsample the cloud, e.g. to a voxel grid)")
        finite = np.isfinite(points).all(axis=1)
        if not finite.all():
            index = int(np.flatnonzero(~finite)[0])
            raise InvalidScenario(f"{name}.points: non-finite coordinate in point {index} "
                                  f"({points[index].tolist()!r})")
        points.setflags(write=False)
        object.__setattr__(self, "points", points)
        if not isinstance(self.label, str):
            raise InvalidScenario(f"{name}.label: expected a string, got {self.label!r}")
        check_common(self, "point_cloud")
        object.__setattr__(self, "_tree", cKDTree(points))

    @classmethod
    def from_flat(cls, values: ArrayLike, dim: int, radius: float, **common: Any) -> PointCloud:
        """From ``x0 y0 [z0] x1 ...`` (``dim`` values per point), as on the wire."""
        name = obstacle_label("point_cloud", common.get("id", ""))
        if dim not in (2, 3):
            raise InvalidScenario(f"{name}.dim: {dim} (2 or 3; 0 means 3)")
        flat = np.asarray(values, dtype=np.float64)
        if flat.size % dim:
            raise InvalidScenario(f"{name}.points: {flat.size} values are not a whole number of "
                                  f"{dim}-D points")
        if flat.size // dim > MAX_CLOUD_POINTS:
            raise InvalidScenario(f"{name}.points: {flat.size // dim} points exceed the limit of "
                                  f"{MAX_CLOUD_POINTS} (downsample the cloud, e.g. to a voxel grid)")
        return cls(flat.reshape(-1, dim), radius, **common)

    @property
    def dim(self) -> int:
        return int(self.points.shape[1])

    @property
    def size(self) -> int:
        """Number of points."""
        return int(self.points.shape[0])

    def nearest_index(self, start: FloatArray, end: FloatArray) -> int:
        """Index of the point nearest the segment ``start``-``end`` (module docstring)."""
        tree = self._tree
        direction = end - start
        length_sq = float(direction @ direction)
        middle = 0.5 * (start + end)
        _, first = tree.query(middle)
        if length_sq == 0.0:
            return int(first)
        offset = self.points[first] - start
        t = min(1.0, max(0.0, float(offset @ direction) / length_sq))
        bound = float(np.linalg.norm(offset - t * direction))
        reach = bound + 0.5 * np.sqrt(length_sq)
        candidates = np.asarray(tree.query_ball_point(middle, reach * (1.0 + 1e-12) + 1e-15,
                                                      return_sorted=True), dtype=np.intp)
        if candidates.size <= 1:
            return int(first)
        offsets = self.points[candidates] - start
        ts = np.clip(offsets @ direction / length_sq, 0.0, 1.0)
        gaps = offsets - ts[:, None] * direction
        return int(candidates[int(np.argmin(np.einsum("ij,ij->i", gaps, gaps)))])

    def nearest_core(self, start: FloatArray, end: FloatArray) -> FloatArray:
        """The point ``c_k*`` nearest the segment: the core of the ball that is nearest."""
        return self.points[self.nearest_index(start, end)]
