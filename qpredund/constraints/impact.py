"""Moved to :mod:`qpredund.limits.impact` (kept so that existing imports keep working)."""

from __future__ import annotations

from ..limits.impact import ImpactLimit, impact_rows

__all__ = ["ImpactLimit", "impact_rows"]
