"""Obstacles as values: circles (planar), spheres and capsules (branches, 2-D or 3-D).

Every obstacle is the set of points within ``radius`` (m) of its *core*: a point (circle, sphere) or
a segment ``a``-``b`` (capsule). Distances to it are distances to the core minus the radius
(:mod:`qpredund.geometry.distance`).

``flexible`` marks the paper's "extended workspace" (its Fig. 1): a flexible obstacle (a twig, a
leaf, an immature fruit) may be brushed, at an approach speed of at most ``max_impact_speed`` (m/s);
a rigid one (``flexible=False``, the default: a trunk, a main branch) must never be touched, so its
``max_impact_speed`` is 0. The obstacles only carry these numbers; the controller's collision rows
and the simulation's contact checks enforce them.

Construction validates and raises :class:`~qpredund.errors.InvalidScenario` naming the obstacle's
``id``, the field and the value (the fields every kind has: :mod:`.common`).

:data:`Obstacle` is any of them, a :class:`~qpredund.geometry.pointcloud.PointCloud` too;
:func:`surface_points` samples the surfaces of spheres and capsules into the points of a cloud.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray
from ..errors import InvalidScenario
from .common import check_common, obstacle_label
from .pointcloud import PointCloud


def _point(value: ArrayLike, name: str, field_name: str, dims: tuple[int, ...]) -> FloatArray:
    try:
        point = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidScenario(f"{name}.{field_name}: not a numeric point ({exc})") from None
    if point.ndim != 1 or point.size not in dims:
        raise InvalidScenario(
            f"{name}.{field_name}: expected {' or '.join(map(str, dims))} coordinates, "
            f"got {value!r}")
    if not np.isfinite(point).all():
        raise InvalidScenario(f"{name}.{field_name}: non-finite coordinate in {value!r}")
    point.setflags(write=False)
    return point


@dataclass(frozen=True, eq=False)
class _Ball:
    """Points within ``radius`` (m) of ``center`` (m); Circle and Sphere differ only in dimension."""

    center: FloatArray
    radius: float
    id: str = ""
    flexible: bool = False
    max_impact_speed: float = 0.0

    _KIND: ClassVar[str] = "ball"
    _DIM: ClassVar[int] = 0

    if TYPE_CHECKING:  # what the generated __init__ accepts (__post_init__ converts and checks)
        def __init__(self, center: ArrayLike, radius: float, id: str = "", flexible: bool = False,
                     max_impact_speed: float = 0.0) -> None: ...

    def __post_init__(self) -> None:
        object.__setattr__(self, "center",
                           _point(self.center, obstacle_label(self._KIND, self.id), "center",
                                  (self._DIM,)))
        check_common(self, self._KIND)

    @property
    def dim(self) -> int:
        return self._DIM

    def core(self) -> tuple[FloatArray, FloatArray]:
        """The core segment: the centre, twice."""
        return self.center, self.center


class Circle(_Ball):
    """Disc of ``radius`` (m) about ``center`` (2,), m: a planar obstacle."""

    _KIND = "circle"
    _DIM = 2


class Sphere(_Ball):
    """Ball of ``radius`` (m) about ``center`` (3,), m."""

    _KIND = "sphere"
    _DIM = 3


@dataclass(frozen=True, eq=False)
class Capsule:
    """Points within ``radius`` (m) of the segment ``a``-``b`` (both (2,) or both (3,), m): a branch."""

    a: FloatArray
    b: FloatArray
    radius: float
    id: str = ""
    flexible: bool = False
    max_impact_speed: float = 0.0

    if TYPE_CHECKING:  # what the generated __init__ accepts (__post_init__ converts and checks)
        def __init__(self, a: ArrayLike, b: ArrayLike, radius: float, id: str = "",
                     flexible: bool = False, max_impact_speed: float = 0.0) -> None: ...

    def __post_init__(self) -> None:
        name = obstacle_label("capsule", self.id)
        a = _point(self.a, name, "a", (2, 3))
        b = _point(self.b, name, "b", (2, 3))
        if a.size != b.size:
            raise InvalidScenario(
                f"{name}: a has {a.size} coordinates but b has {b.size} (both 2 or both 3)")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        check_common(self, "capsule")

    @property
    def dim(self) -> int:
        return int(self.a.size)

    def core(self) -> tuple[FloatArray, FloatArray]:
        """The core segment ``(a, b)``."""
        return self.a, self.b


#: Any obstacle.
Obstacle = Circle | Sphere | Capsule | PointCloud


def core_points(obstacle: Obstacle) -> tuple[FloatArray, ...]:
    """The points an obstacle is grown from by its ``radius`` (m): a ball's centre (twice), a
    capsule's ``a`` and ``b``, a cloud's points. For bounds, cameras and labels."""
    if isinstance(obstacle, PointCloud):
        return tuple(obstacle.points)
    return obstacle.core()


def surface_points(obstacles: Sequence[Any], count: int, rng: np.random.Generator) -> FloatArray:
    """``count`` points on the surfaces of 3-D ``obstacles`` (spheres, capsules), spread by area,
    (count, 3) m: a stand-in for what a depth camera sees of a scene (for tests and examples)."""
    areas = []
    for obstacle in obstacles:
        if not isinstance(obstacle, (Sphere, Capsule)) or obstacle.dim != 3:
            raise InvalidScenario(f"surface_points: {type(obstacle).__name__} {obstacle.id!r} is "
                                  "not a 3-D sphere or capsule")
        area = 4.0 * np.pi * obstacle.radius ** 2
        if isinstance(obstacle, Capsule):
            area += 2.0 * np.pi * obstacle.radius * float(np.linalg.norm(obstacle.b - obstacle.a))
        areas.append(area)
    which = rng.choice(len(areas), size=count, p=np.asarray(areas) / np.sum(areas))
    directions = rng.normal(size=(count, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    points = np.empty((count, 3))
    for k, obstacle in enumerate(obstacles):
        mask = which == k
        if isinstance(obstacle, Capsule):
            core = obstacle.a + rng.uniform(size=(int(mask.sum()), 1)) * (obstacle.b - obstacle.a)
        else:
            core = obstacle.center
        points[mask] = core + obstacle.radius * directions[mask]
    return points
