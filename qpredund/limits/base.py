"""The small base class every limit derives from, and the assembly of a list of limits.

A :class:`Limit` is a frozen value holding its own parameters (validated at construction, errors
naming ``constraints.<field>``); per step it gives labelled rows ``G qd <= h``
(:meth:`Limit.compute_rows`) from the :class:`~qpredund.state.StepState`, as mink's
``Limit.compute_qp_inequalities(configuration, dt)``. The row count depends only on the robot and
the obstacle list, never on ``q``: a row that does not bind carries ``h = +inf``
(:mod:`.rows`), so the solvers' workspaces, set up per row count, survive from step to step.

Limits on the joint velocities themselves (:class:`JointIntervalLimit`: position and acceleration
limits) also narrow the interval the limits after them see (:meth:`Limit.interval`), and their
rows are active only where tighter than the interval they were intersected with. A limit with
``bounds_variables`` (the velocity limit) gives the QP's variable bounds ``lb <= qd <= ub``
instead of rows.
"""

from __future__ import annotations

import abc
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from ..arrays import FloatArray
from .rows import InequalityRows, joint_bound_rows

if TYPE_CHECKING:
    from ..state import StepState


class Limit(abc.ABC):
    """A source of labelled inequality rows ``G qd <= h`` (module docstring)."""

    #: The interval of :meth:`interval` is the QP's variable bounds (the velocity box), not rows.
    bounds_variables: ClassVar[bool] = False

    @abc.abstractmethod
    def compute_rows(self, state: StepState) -> InequalityRows:
        """The rows at ``state``: a count fixed per robot and obstacle list, one label each."""

    def interval(self, state: StepState) -> tuple[FloatArray, FloatArray] | None:
        """The joint-velocity interval (rad/s) this limit leaves to the limits after it, inside
        ``state.interval``; ``None``: it does not narrow the joints' velocities."""
        return None

    def check_period(self, dt: float) -> None:
        """Raise :class:`~qpredund.errors.InvalidScenario` when the limit cannot work at the
        control period ``dt`` (s); called once where the limits are built, not per step."""
        return None


class JointIntervalLimit(Limit):
    """A limit that is an interval ``[lo, hi]`` per joint, rad/s (module docstring).

    Rows ``qd_j <= hi_j`` and ``-qd_j <= -lo_j``, labelled ``"<kind>:<joint>/upper|lower"``, two per
    joint always; a side is active only where strictly tighter than ``state.interval``.
    """

    kind: ClassVar[str]

    @abc.abstractmethod
    def joint_interval(self, state: StepState) -> tuple[FloatArray, FloatArray]:
        """``(lo, hi)`` (dof,), rad/s, within ``[state.lower, state.upper]``, ``lo <= hi``."""

    def relaxation(self, state: StepState) -> FloatArray | None:
        """``r`` per joint (dof,): how far both sides widen per unit of the controller's
        relaxation ``sigma``; ``None``: hard rows."""
        return None

    def compute_rows(self, state: StepState) -> InequalityRows:
        lower, upper = self.joint_interval(state)
        rows = joint_bound_rows(self.kind, state.robot.joint_names, lower, upper, state.lower,
                                state.upper)
        widening = self.relaxation(state)
        return rows if widening is None else replace(rows, relaxation=np.repeat(widening, 2))

    def interval(self, state: StepState) -> tuple[FloatArray, FloatArray] | None:
        return self.joint_interval(state)


def assemble_limits(state: StepState, limits: Sequence[Limit]
                    ) -> tuple[FloatArray, FloatArray, InequalityRows]:
    """``(lb, ub, rows)``: the variable bounds and every limit's rows, in the order of ``limits``.

    Each limit sees the joint-velocity interval the limits before it left (``state.interval``);
    ``lb, ub`` are the intervals of the ``bounds_variables`` limits (unbounded without one).
    """
    dof = state.dof
    lower, upper = np.full(dof, -np.inf), np.full(dof, np.inf)
    parts = []
    current = state
    for limit in limits:
        parts.append(limit.compute_rows(current))
        narrowed = limit.interval(current)
        if narrowed is not None:
            if limit.bounds_variables:
                lower, upper = narrowed
            current = current.within(*narrowed)
    return lower, upper, InequalityRows.stack(parts, dof)
