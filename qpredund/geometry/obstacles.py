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
``id``, the field and the value.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray
from ..errors import InvalidScenario


def _label(kind: str, obstacle_id: str) -> str:
    return f"{kind} {obstacle_id!r}" if obstacle_id else kind


def _point(value: ArrayLike, label: str, field_name: str, dims: tuple[int, ...]) -> FloatArray:
    try:
        point = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidScenario(f"{label}.{field_name}: not a numeric point ({exc})") from None
    if point.ndim != 1 or point.size not in dims:
        raise InvalidScenario(
            f"{label}.{field_name}: expected {' or '.join(map(str, dims))} coordinates, "
            f"got {value!r}")
    if not np.isfinite(point).all():
        raise InvalidScenario(f"{label}.{field_name}: non-finite coordinate in {value!r}")
    point.setflags(write=False)
    return point


def _check_common(obstacle: _Ball | Capsule | PointCloud, kind: str) -> None:
    label = _label(kind, obstacle.id)
    if not isinstance(obstacle.id, str):
        raise InvalidScenario(f"{kind}.id: expected a string, got {obstacle.id!r}")
    for field_name in ("radius", "max_impact_speed"):
        value = getattr(obstacle, field_name)
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InvalidScenario(f"{label}.{field_name}: not a number: {value!r}") from None
        if not np.isfinite(number) or number < 0.0:
            raise InvalidScenario(f"{label}.{field_name}: must be finite and >= 0, got {value!r}")
        object.__setattr__(obstacle, field_name, number)
    if not isinstance(obstacle.flexible, (bool, np.bool_)):
        raise InvalidScenario(f"{label}.flexible: expected true or false, got {obstacle.flexible!r}")
    object.__setattr__(obstacle, "flexible", bool(obstacle.flexible))
    if not obstacle.flexible and obstacle.max_impact_speed > 0.0:
        raise InvalidScenario(
            f"{label}.max_impact_speed: {obstacle.max_impact_speed!r} m/s on a rigid obstacle, "
            f"which must never be touched (set flexible = true to allow brushing it)")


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
                           _point(self.center, _label(self._KIND, self.id), "center", (self._DIM,)))
        _check_common(self, self._KIND)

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
        label = _label("capsule", self.id)
        a = _point(self.a, label, "a", (2, 3))
        b = _point(self.b, label, "b", (2, 3))
        if a.size != b.size:
            raise InvalidScenario(
                f"{label}: a has {a.size} coordinates but b has {b.size} (both 2 or both 3)")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        _check_common(self, "capsule")

    @property
    def dim(self) -> int:
        return int(self.a.size)

    def core(self) -> tuple[FloatArray, FloatArray]:
        """The core segment ``(a, b)``."""
        return self.a, self.b


from .pointcloud import PointCloud  # noqa: E402 - it uses _check_common above

#: Any obstacle.
Obstacle = Circle | Sphere | Capsule | PointCloud


def core_points(obstacle: Obstacle) -> tuple[FloatArray, ...]:
    """The points an obstacle is grown from by its ``radius`` (m): a ball's centre (twice), a
    capsule's ``a`` and ``b``, a cloud's points. For bounds, cameras and labels."""
    if isinstance(obstacle, PointCloud):
        return tuple(obstacle.points)
    return obstacle.core()
