"""Joint acceleration limits as joint-velocity bounds around the previous command (relaxable).

With the previous command ``qd_prev_j`` (rad/s), the acceleration limit ``a_j`` (rad/s^2) and the
control period ``dt`` (s), a command may change by at most ``a_j dt`` per step::

    qd_prev_j - a_j dt  <=  qd_j  <=  qd_prev_j + a_j dt                               [rad/s]

**Conflicts.** This interval is intersected with the interval ``[lo, hi]`` the limits before it
left (position limits inside the velocity bounds). They can be disjoint: a joint moving fast
towards its position limit whose allowed speed shrinks faster than ``a_j dt`` per step, a start
outside the limits whose recovery speed is more than ``a_j dt`` away from the previous command, a
velocity bound lowered under a moving arm. Then **position and velocity limits win and the
acceleration limit is relaxed to the nearest feasible interval**: element-wise

    acc_lo = clip(qd_prev_j - a_j dt, lo, hi),    acc_hi = clip(qd_prev_j + a_j dt, lo, hi)

which is the acceleration interval itself when it overlaps ``[lo, hi]`` (their intersection) and
otherwise the end point of ``[lo, hi]`` nearest to it (the joint then brakes or accelerates as hard
as the hard limits demand). Why this way round: exceeding a velocity bound or a position limit
breaks the actuator or the arm; exceeding an acceleration limit for one step only costs a jerk.
``acc_lo <= acc_hi`` always (clipping is monotone), so this rule alone never makes a QP
infeasible. The rows are the only relaxable ones: the controller's ``sigma`` widens both sides of
joint ``j`` by ``sigma a_j dt`` where even rest conflicts with a hard row
(:mod:`qpredund.formulation`).

Rows ``acceleration:<joint>/upper|lower``; option ``qddot_max`` (unset: no rows).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ..state import StepState
from .base import JointIntervalLimit
from .registry import LimitEntry, Option, joint_values, parse_per_joint, per_joint


def acceleration_velocity_interval(qdot_previous: FloatArray, qddot_max: FloatArray, dt: float,
                                   lower: FloatArray, upper: FloatArray
                                   ) -> tuple[FloatArray, FloatArray]:
    """``(acc_lo, acc_hi)`` (dof,), rad/s: the acceleration bounds relaxed into ``[lower, upper]``."""
    with np.errstate(invalid="ignore"):
        step = qddot_max * dt                      # +inf where there is no limit
    acc_lo = np.clip(qdot_previous - step, lower, upper)
    acc_hi = np.clip(qdot_previous + step, lower, upper)
    return acc_lo, acc_hi


@dataclass(frozen=True)
class AccelerationLimit(JointIntervalLimit):
    """``|qd - qd_prev| <= qddot_max dt``, relaxable (module docstring).

    Attributes:
        qddot_max: rad/s^2, one value for every joint or one per joint (``+inf``: none on a joint).
    """

    qddot_max: FloatArray

    kind = "acceleration"

    def __post_init__(self) -> None:
        object.__setattr__(self, "qddot_max", parse_per_joint(self.qddot_max, "qddot_max",
                                                              positive=True))

    def _limits(self, state: StepState) -> FloatArray:
        values = joint_values(self.qddot_max, "qddot_max", state.dof)
        assert values is not None
        return values

    def joint_interval(self, state: StepState) -> tuple[FloatArray, FloatArray]:
        assert state.qdot_previous is not None  # StepState fills zeros
        return acceleration_velocity_interval(state.qdot_previous, self._limits(state), state.dt,
                                              state.lower, state.upper)

    def relaxation(self, state: StepState) -> FloatArray:
        limits = self._limits(state)
        with np.errstate(invalid="ignore"):
            return np.where(np.isfinite(limits), limits * state.dt, 0.0)


def _build(values: Mapping[str, Any]) -> tuple[AccelerationLimit, ...]:
    qddot_max = values["qddot_max"]
    return () if qddot_max is None else (AccelerationLimit(qddot_max),)


ENTRY = LimitEntry("acceleration", (
    Option("qddot_max", "per_joint", None, per_joint("qddot_max", positive=True),
           "rad/s^2, one value or one per joint; unset: no acceleration rows"),
), _build, order=50)
