"""Moved to :mod:`qpredund.limits.position` (kept so that existing imports keep working)."""

from __future__ import annotations

from ..limits.position import PositionLimit, position_velocity_interval

__all__ = ["PositionLimit", "position_velocity_interval"]
