"""Moved to :mod:`qpredund.limits.collision` (kept so that existing imports keep working)."""

from __future__ import annotations

from ..limits.collision import (
                                MIN_ROW_NORM,
                                DamperLimit,
                                approach_row,
                                approach_speeds,
                                damper_rows,
                                obstacle_label,
)

__all__ = ["MIN_ROW_NORM", "DamperLimit", "approach_row", "approach_speeds", "damper_rows",
           "obstacle_label"]
