"""Moved to :mod:`qpredund.limits.rows` (kept so that existing imports keep working)."""

from __future__ import annotations

from ..limits.rows import InequalityRows, joint_bound_rows

__all__ = ["InequalityRows", "joint_bound_rows"]
