"""Moved to :mod:`qpredund.limits.acceleration` (kept so that existing imports keep working)."""

from __future__ import annotations

from ..limits.acceleration import AccelerationLimit, acceleration_velocity_interval

__all__ = ["AccelerationLimit", "acceleration_velocity_interval"]
