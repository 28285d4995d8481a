"""What every obstacle kind checks alike: its label in messages and its common fields.

Every obstacle (:mod:`.obstacles`, :mod:`.pointcloud`) has an ``id``, a ``radius`` (m), a
``flexible`` flag and a ``max_impact_speed`` (m/s); :func:`check_common` validates and normalises
them on the frozen dataclass, raising :class:`~qpredund.errors.InvalidScenario` that names the
obstacle, the field and the value.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..errors import InvalidScenario


class _Common(Protocol):
    """The fields :func:`check_common` reads. Read-only here because the obstacles are frozen
    dataclasses: it rewrites them through ``object.__setattr__``, as plain ``float`` and ``bool``."""

    @property
    def id(self) -> str: ...
    @property
    def radius(self) -> float: ...
    @property
    def flexible(self) -> bool: ...
    @property
    def max_impact_speed(self) -> float: ...


def obstacle_label(kind: str, obstacle_id: str) -> str:
    """How messages name an obstacle: ``"capsule 'trunk'"``, or the kind alone without an id."""
    return f"{kind} {obstacle_id!r}" if obstacle_id else kind


def check_common(obstacle: _Common, kind: str) -> None:
    """Validate ``id``, ``radius``, ``max_impact_speed`` (finite, >= 0) and ``flexible`` (a rigid
    obstacle's ``max_impact_speed`` must be 0), and store the numbers as ``float`` and ``bool``."""
    name = obstacle_label(kind, obstacle.id)
    if not isinstance(obstacle.id, str):
        raise InvalidScenario(f"{kind}.id: expected a string, got {obstacle.id!r}")
    for field_name in ("radius", "max_impact_speed"):
        value = getattr(obstacle, field_name)
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InvalidScenario(f"{name}.{field_name}: not a number: {value!r}") from None
        if not np.isfinite(number) or number < 0.0:
            raise InvalidScenario(f"{name}.{field_name}: must be finite and >= 0, got {value!r}")
        object.__setattr__(obstacle, field_name, number)
    if not isinstance(obstacle.flexible, (bool, np.bool_)):
        raise InvalidScenario(f"{name}.flexible: expected true or false, got {obstacle.flexible!r}")
    object.__setattr__(obstacle, "flexible", bool(obstacle.flexible))
    if not obstacle.flexible and obstacle.max_impact_speed > 0.0:
        raise InvalidScenario(
            f"{name}.max_impact_speed: {obstacle.max_impact_speed!r} m/s on a rigid obstacle, "
            f"which must never be touched (set flexible = true to allow brushing it)")
