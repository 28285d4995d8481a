"""Joint position limits as joint-velocity bounds over one control period.

For joint ``j`` at ``q_j`` (rad) with limits ``[q_min_j, q_max_j]``, period ``dt`` (s) and gain
``g`` in (0, 1], the step ``q_j + qd_j dt`` may cover at most the fraction ``g`` of the remaining
range on either side (Pink's configuration limit)::

    p_lo = g (q_min_j - q_j) / dt  <=  qd_j  <=  g (q_max_j - q_j) / dt = p_hi          [rad/s]

Inside the limits ``p_lo <= 0 <= p_hi``: rest is always allowed, and a joint approaching a limit is
slowed geometrically (the gap shrinks by ``1 - g`` per step at most), so it never crosses it.

**Outside the limits** (a start beyond them, or a limit changed under a running arm) the violated
side's bound is negative for ``q_j > q_max_j``: the joint *must* move back. Asked literally
(``g`` times the violation per step) that speed can exceed the velocity bound, and a joint pinned
to its velocity bound leaves the task nothing; so the required recovery speed is capped at the
fraction ``rho`` (``recovery_fraction``) of the velocity bound on that side::

    q_j > q_max_j:   p_hi = -min(g (q_j - q_max_j) / dt,  rho |qdot_min_j|)   (< 0 for rho > 0)
    q_j < q_min_j:   p_lo = +min(g (q_min_j - q_j) / dt,  rho |qdot_max_j|)

The other side keeps its formula (a large bound away from the violated limit), so ``p_lo < p_hi``:
the joint moves back at least at the recovery speed and at most at its velocity bound, and the
rest of the arm keeps its freedom for the task. ``rho = 0`` only forbids going further out.

**Intersection with the velocity bounds** ``[v_lo, v_hi]`` (the interval the limits before it
left: the velocity box): ``lo = clip(p_lo, v_lo, v_hi)``, ``hi = clip(p_hi, v_lo, v_hi)``.
Clipping is monotone, so ``lo <= hi`` always, and where the two conflict **the velocity bounds
win**: they are actuator limits that no command may exceed, while a position bound only shapes how
fast the limit is approached or left. Infinite limits (``q_max = +inf``) give infinite ``p_hi``.

Rows ``position:<joint>/upper|lower``; options ``position_limits`` (on/off), ``position_gain``,
``recovery_fraction``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ..state import StepState
from .base import JointIntervalLimit
from .registry import LimitEntry, Option, flag, number, parse_number


def position_velocity_interval(q: FloatArray, q_min: FloatArray, q_max: FloatArray,
                               velocity_lower: FloatArray, velocity_upper: FloatArray, *,
                               dt: float, gain: float,
                               recovery_fraction: float) -> tuple[FloatArray, FloatArray]:
    """``(lo, hi)`` (dof,), rad/s: the position-limit bounds intersected with the velocity bounds.

    Formulas and the conflict rule are in the module docstring; ``lo <= hi`` holds element-wise
    and both lie in ``[velocity_lower, velocity_upper]``.
    """
    with np.errstate(invalid="ignore", over="ignore"):
        p_hi = gain * (q_max - q) / dt
        p_lo = gain * (q_min - q) / dt
        # The recovery cap rho |v|, written so that rho = 0 with an infinite bound gives 0, not NaN.
        cap_down = np.where(recovery_fraction > 0.0, recovery_fraction * np.abs(velocity_lower), 0.0)
        cap_up = np.where(recovery_fraction > 0.0, recovery_fraction * np.abs(velocity_upper), 0.0)
    above = q > q_max
    below = q < q_min
    p_hi = np.where(above, -np.minimum(-p_hi, cap_down), p_hi)
    p_lo = np.where(below, np.minimum(p_lo, cap_up), p_lo)
    lo = np.clip(p_lo, velocity_lower, velocity_upper)
    hi = np.clip(p_hi, velocity_lower, velocity_upper)
    return lo, hi


@dataclass(frozen=True)
class PositionLimit(JointIntervalLimit):
    """``q_min <= q + qd dt <= q_max`` as velocity bounds (module docstring).

    Attributes:
        gain: ``g`` in (0, 1]: the fraction of the remaining range a joint may cover in one step.
        recovery_fraction: ``rho`` in [0, 1]: the largest recovery speed of a joint outside its
            limits, as a fraction of its velocity bound (0: only "no further out").
    """

    gain: float = 0.5
    recovery_fraction: float = 0.5

    kind = "position"

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", parse_number(self.gain, "position_gain", positive=True,
                                                      maximum=1.0))
        object.__setattr__(self, "recovery_fraction", parse_number(
            self.recovery_fraction, "recovery_fraction", maximum=1.0))

    def joint_interval(self, state: StepState) -> tuple[FloatArray, FloatArray]:
        robot = state.robot
        return position_velocity_interval(
            state.q, np.asarray(robot.q_min), np.asarray(robot.q_max), state.lower, state.upper,
            dt=state.dt, gain=self.gain, recovery_fraction=self.recovery_fraction)


def _build(values: Mapping[str, Any]) -> tuple[PositionLimit, ...]:
    if not values["position_limits"]:
        return ()
    return (PositionLimit(values["position_gain"], values["recovery_fraction"]),)


ENTRY = LimitEntry("position", (
    Option("position_limits", "flag", True, flag("position_limits"),
           "the robot's q_min/q_max as velocity bounds over dt"),
    Option("position_gain", "number", 0.5,
           number("position_gain", positive=True, maximum=1.0), "g in (0, 1]"),
    Option("recovery_fraction", "number", 0.5, number("recovery_fraction", maximum=1.0),
           "rho in [0, 1]: recovery speed outside the limits, fraction of the velocity bound"),
), _build, order=40)
