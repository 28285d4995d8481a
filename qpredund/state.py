"""The per-step state every term and limit reads: the robot, ``q``, ``dt``, the previous command.

One :class:`StepState` is built per control step (Pink's ``Configuration``, mink's
``Configuration`` with ``dt`` beside it): validated once, here, then read by every
:mod:`~qpredund.terms` term and :mod:`~qpredund.limits` limit. The kinematics they share are
computed once per state and cached in it: the control points' Jacobians (the reference term),
the end-effector Jacobian (the task), the link segments and the link-obstacle clearances (the
damper and impact limits read the same clearances).

``interval`` is the joint-velocity interval (rad/s) the limits before a limit left: a limit that
narrows the joints' velocities (velocity, position, acceleration) is intersected with it, so
that, as before, velocity bounds win over position limits and both over acceleration limits
(:mod:`qpredund.limits.position`, :mod:`qpredund.limits.acceleration`). It is set by
:func:`qpredund.limits.assemble_limits`, never by a user.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .arrays import FloatArray
from .errors import InvalidScenario
from .geometry.distance import Clearance, clearances
from .geometry.obstacles import Obstacle
from .robots.base import Robot, joint_positions


@dataclass(frozen=True, eq=False)
class StepState:
    """The state of one control step.

    Attributes:
        robot: the kinematic model.
        q: joint positions (dof,), rad (validated: finite, one per joint).
        dt: the control period, s (> 0).
        qdot_previous: the previous command (dof,), rad/s; ``None`` = at rest (zeros).
        obstacles: the obstacles the collision limits keep the links from.
        interval: ``(lower, upper)`` (dof,), rad/s: the joint-velocity interval left by the limits
            before the one reading it (``None``: unbounded); see the module docstring.
    """

    robot: Robot
    q: FloatArray
    dt: float = 0.01
    qdot_previous: FloatArray | None = None
    obstacles: tuple[Obstacle, ...] = ()
    interval: tuple[FloatArray, FloatArray] | None = None
    _cache: dict[Any, Any] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "q", joint_positions(self.robot, self.q))
        dt = self.dt
        if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)) or not (
                np.isfinite(dt) and dt > 0.0):
            raise InvalidScenario(f"constraints.dt: must be finite and > 0, got {dt!r}")
        set_(self, "dt", float(dt))
        dof = self.robot.dof
        previous = self.qdot_previous
        if previous is None:
            previous = np.zeros(dof)
        else:
            previous = np.array(previous, dtype=np.float64).reshape(-1)
            if previous.size == 1:
                previous = np.full(dof, float(previous[0]))
            if previous.size != dof:
                raise InvalidScenario(f"constraints.qdot_previous: has {previous.size} values, "
                                      f"expected 1 or {dof} (one per joint)")
            if not np.isfinite(previous).all():
                j = int(np.flatnonzero(~np.isfinite(previous))[0])
                raise InvalidScenario(f"constraints.qdot_previous[{j}]: must be finite, "
                                      f"got {float(previous[j])!r}")
        previous.setflags(write=False)
        set_(self, "qdot_previous", previous)
        set_(self, "obstacles", tuple(self.obstacles))

    @property
    def dof(self) -> int:
        return int(self.robot.dof)

    @property
    def lower(self) -> FloatArray:
        """The lower end of :attr:`interval` (``-inf`` without one), rad/s."""
        return np.full(self.dof, -np.inf) if self.interval is None else self.interval[0]

    @property
    def upper(self) -> FloatArray:
        """The upper end of :attr:`interval` (``+inf`` without one), rad/s."""
        return np.full(self.dof, np.inf) if self.interval is None else self.interval[1]

    def within(self, lower: FloatArray, upper: FloatArray) -> StepState:
        """The same state (sharing its cached kinematics) with ``interval = (lower, upper)``."""
        narrowed = copy.copy(self)
        object.__setattr__(narrowed, "interval", (lower, upper))
        return narrowed

    # -- kinematics, computed once per state ----------------------------------------------------

    @cached_property
    def point_jacobians(self) -> Mapping[str, FloatArray]:
        """``J_i`` (workspace_dim x dof), m/rad, of every control point at ``q``."""
        return self.robot.point_jacobians(self.q)

    @cached_property
    def ee_jacobian(self) -> FloatArray:
        """``J_n`` (ee_task_size x dof) at ``q``."""
        return self.robot.ee_jacobian(self.q)

    @cached_property
    def segments(self) -> list[tuple[str, FloatArray, FloatArray]]:
        """The robot's link segments ``(name, start, end)`` at ``q``, m."""
        return self.robot.segments(self.q)

    def clearances(self, link_radius: float, link_radii: Mapping[str, float]
                   ) -> Sequence[Clearance]:
        """:func:`~qpredund.geometry.clearances` of every segment to every obstacle (segment by
        segment, then obstacle by obstacle), computed once per radius setting."""
        key = ("clearances", float(link_radius), tuple(sorted(link_radii.items())))
        found = self._cache.get(key)
        if found is None:
            found = self._cache[key] = clearances(self.robot, self.q, self.obstacles,
                                                  link_radius, link_radii)
        return found


def step_state(robot: Robot, q: ArrayLike, *, dt: float = 0.01,
               qdot_previous: ArrayLike | None = None,
               obstacles: Sequence[Obstacle] = ()) -> StepState:
    """:class:`StepState` from plain values (``q`` and ``qdot_previous`` as any array-like)."""
    previous = None if qdot_previous is None else np.asarray(qdot_previous, dtype=np.float64)
    return StepState(robot, np.asarray(q, dtype=np.float64), dt, previous, tuple(obstacles))
