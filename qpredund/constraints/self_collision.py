"""Moved to :mod:`qpredund.limits.self_collision` (kept so that existing imports keep working).

The functions take the collision parameters (:class:`~qpredund.limits.ClearanceParameters`, or a
:class:`~qpredund.constraints.ConstraintOptions`, which has the same attributes).
"""

from __future__ import annotations

from ..limits.self_collision import (
                                     SelfCollisionLimit,
                                     pair_clearance,
                                     self_clearances,
                                     self_collision_pairs,
                                     self_collision_rows,
)

__all__ = ["SelfCollisionLimit", "pair_clearance", "self_clearances", "self_collision_pairs",
           "self_collision_rows"]
