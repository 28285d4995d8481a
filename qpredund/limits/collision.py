"""Rigid obstacles: the velocity damper (Faverjon & Tournassoud 1987; Kanoun et al. 2011).

For a link segment and a rigid obstacle with signed clearance ``d`` (m,
:func:`~qpredund.geometry.segment_proximity`: distance between the link's capsule and the
obstacle), closest link point ``p`` and unit normal ``n`` from the obstacle towards ``p``, the rate of
change of the clearance is ``dd/dt = n^T J_p qd`` (m/s) with ``J_p`` the Jacobian of ``p`` fixed to the
link (:meth:`~qpredund.robots.Robot.segment_point_jacobian`). Within the influence distance ``d_i``
the damper bounds how fast the clearance may shrink::

    n^T J_p qd  >=  -xi (d - d_s) / (d_i - d_s)        for d < d_i                    (m/s)

i.e. the row ``(-n^T J_p) qd <= xi (d - d_s) / (d_i - d_s)`` of ``G qd <= h``, with ``d_s`` the
safety distance and ``xi`` the damper gain (m/s). In continuous time ``d - d_s`` then decays at
most exponentially (rate ``xi / (d_i - d_s)``), so a clearance above ``d_s`` never reaches it; a
clearance already below ``d_s`` gives a negative bound and the row *demands* separation at that
rate (which may be infeasible together with the task: the controller then scales the task, or
reports ``infeasible``). The row acts only along the approach direction: moving away
(``n^T J_p qd > 0``) and moving tangentially are never slowed. It is a one-sided,
first-order condition: the paper's references only *ask* links to keep away, this row makes the QP
*guarantee* it (to the discretisation error of one step, which ``d_s`` absorbs).

One row per (segment, rigid obstacle) pair, always (inactive: ``h = +inf``), labelled
``"damper:<segment>/<obstacle id>"``. A pair no joint can influence (``|J_p^T n|`` below
:data:`MIN_ROW_NORM`, e.g. the fixed base segment) is inactive too: its row could only make the
problem infeasible, never move the arm. On with the option ``collision``
(parameters: :mod:`.clearance`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ..geometry.distance import Clearance, clearances
from ..geometry.obstacles import Obstacle
from ..robots.base import Robot
from ..state import StepState
from .clearance import ClearanceLimit, ClearanceParameters
from .registry import LimitEntry
from .rows import InequalityRows

#: A collision row shorter than this (m/rad) is treated as zero: no joint moves the point along ``n``.
MIN_ROW_NORM = 1e-9


def obstacle_label(clearance: Clearance, index: int) -> str:
    """``"<segment>/<obstacle id>"`` (``obstacle<index>`` for an obstacle without an id)."""
    return f"{clearance.segment}/{clearance.obstacle.id or f'obstacle{index}'}"


def approach_row(robot: Robot, q: FloatArray, clearance: Clearance) -> FloatArray:
    """``-n^T J_p`` (dof,), m/rad: ``row @ qd`` is the approach speed of the closest point (m/s)."""
    proximity = clearance.proximity
    jacobian = robot.segment_point_jacobian(q, clearance.segment, proximity.point_on_link)
    return -(proximity.normal @ jacobian)


def obstacle_pairs(state: StepState, parameters: ClearanceParameters, *, flexible: bool
                   ) -> list[tuple[int, Clearance]]:
    """``(obstacle index, clearance)`` of every (segment, obstacle) pair whose obstacle is
    ``flexible`` (or rigid), segment by segment, then obstacle by obstacle."""
    count = len(state.obstacles)
    if not count:
        return []
    found = state.clearances(parameters.link_radius, parameters.link_radii)
    return [(k % count, c) for k, c in enumerate(found) if c.obstacle.flexible == flexible]


def damper_rows(robot: Robot, q: FloatArray, pairs: Sequence[tuple[int, Clearance]],
                parameters: ClearanceParameters) -> InequalityRows:
    """The damper rows of the rigid ``(obstacle index, clearance)`` pairs (module docstring)."""
    d_i, d_s, xi = parameters.influence_distance, parameters.safety_distance, parameters.damper_gain
    matrix = np.zeros((len(pairs), robot.dof))
    bound = np.full(len(pairs), np.inf)
    labels = []
    for row, (index, clearance) in enumerate(pairs):
        labels.append(f"damper:{obstacle_label(clearance, index)}")
        d = clearance.distance
        if d >= d_i:
            continue
        coefficients = approach_row(robot, q, clearance)
        if np.linalg.norm(coefficients) < MIN_ROW_NORM:
            continue
        matrix[row] = coefficients
        bound[row] = xi * (d - d_s) / (d_i - d_s)
    return InequalityRows(matrix, bound, tuple(labels))


def state_damper_rows(state: StepState, parameters: ClearanceParameters) -> InequalityRows:
    """:func:`damper_rows` of ``state``'s rigid pairs, computed once per state and parameters
    (the damper and the blocked-task limit both read them)."""
    key = ("damper rows", parameters.influence_distance, parameters.safety_distance,
           parameters.damper_gain, parameters.link_radius,
           tuple(sorted(parameters.link_radii.items())))
    cache = state._cache
    rows = cache.get(key)
    if rows is None:
        rows = cache[key] = damper_rows(state.robot, state.q,
                                        obstacle_pairs(state, parameters, flexible=False),
                                        parameters)
    return rows


@dataclass(frozen=True)
class DamperLimit(ClearanceLimit):
    """The velocity-damper rows of every (segment, rigid obstacle) pair (module docstring)."""

    def compute_rows(self, state: StepState) -> InequalityRows:
        return state_damper_rows(state, self.parameters)


def approach_speeds(robot: Robot, q: FloatArray, qdot: FloatArray, obstacles: Sequence[Obstacle],
                    link_radius: float = 0.0,
                    link_radii: Mapping[str, float] | None = None) -> FloatArray:
    """``-n^T J_p qd`` (m/s) of every (segment, obstacle) pair's closest point at ``q``, (S, O).

    The instantaneous speed at which each link segment approaches each obstacle along the normal
    (negative: moving away); at a contact it is the impact speed the :mod:`.impact` row bounds.
    """
    found = clearances(robot, q, obstacles, link_radius, link_radii)
    speeds = np.array([float(approach_row(robot, q, c) @ qdot) for c in found])
    return speeds.reshape(-1, len(obstacles)) if len(obstacles) else speeds.reshape(0, 0)


def _build(values: Mapping[str, Any]) -> tuple[DamperLimit, ...]:
    return (DamperLimit(ClearanceParameters.from_values(values)),) if values["collision"] else ()


ENTRY = LimitEntry("damper", (), _build, order=10)
