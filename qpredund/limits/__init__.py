"""Limits: labelled inequality rows ``G qd <= h`` of the QP, one class per module (mink's shape).

* :mod:`.velocity`: the joint-velocity box (the QP's variable bounds);
* :mod:`.collision`: rigid obstacles, the velocity damper;
* :mod:`.blocked_task`: near a damper row that blocks the task, the progress it leaves;
* :mod:`.impact`: flexible obstacles, the impact-speed limit;
* :mod:`.self_collision`: the damper between the arm's own segments;
* :mod:`.position`: ``q_min <= q + qd dt <= q_max`` as velocity bounds;
* :mod:`.acceleration`: ``|qd - qd_prev| <= qddot_max dt`` (the only relaxable rows).

Each is a frozen dataclass of its own parameters (:mod:`.base`); :mod:`.clearance` holds the
parameters the collision limits share. :func:`build_limits` turns the flat options of the
scenario's ``[constraints]``, the request's ``Constraints`` and
:class:`~qpredund.limits.ConstraintOptions` into the list, through :mod:`.registry`: each
module listed below registers its ``ENTRY`` on import; rows come in the entries' ``order``.
"""

from __future__ import annotations

from . import acceleration, blocked_task, clearance, collision, impact, position, self_collision
from .acceleration import AccelerationLimit
from .base import JointIntervalLimit, Limit, assemble_limits
from .blocked_task import BlockedTaskLimit
from .clearance import ClearanceLimit, ClearanceParameters
from .collision import DamperLimit
from .impact import ImpactLimit
from .position import PositionLimit
from .registry import (
    STEP_ENTRY,
    LimitEntry,
    Option,
    build_limits,
    entries,
    normalise,
    options,
    register,
    unregister,
)
from .rows import InequalityRows
from .self_collision import SelfCollisionLimit
from .velocity import VelocityLimit

for _module in (clearance, collision, blocked_task, impact, self_collision, position,
                acceleration):
    register(_module.ENTRY)
register(STEP_ENTRY)

from .constraint_options import ConstraintOptions, options_from_table  # noqa: E402 - the registry is filled

__all__ = ["AccelerationLimit", "BlockedTaskLimit", "ClearanceLimit", "ClearanceParameters",
           "ConstraintOptions", "DamperLimit", "ImpactLimit", "InequalityRows", "JointIntervalLimit",
           "Limit", "LimitEntry", "Option", "PositionLimit", "SelfCollisionLimit", "VelocityLimit",
           "assemble_limits", "build_limits", "entries", "normalise", "options", "options_from_table",
           "register", "unregister"]
