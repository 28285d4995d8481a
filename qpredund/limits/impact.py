"""Flexible obstacles: the paper's "velocity limitation at the time of collision".

A flexible obstacle (a leaf, a twig: the "extended workspace" of the paper's Fig. 1) may be
touched and pushed aside, but not struck: the speed at which a link approaches it along the normal
is at most the obstacle's ``max_impact_speed`` ``v_impact`` (m/s). With the closest link point
``p``, its Jacobian ``J_p`` and the unit normal ``n`` from the obstacle towards ``p`` (as in
:mod:`.collision`), the approach speed is ``-n^T J_p qd``, and the row is::

    -n^T J_p qd  <=  v_impact + xi max(d - d_c, 0) / (d_i - d_c)   for d < d_i            (m/s)

ramped in with the clearance like the damper of :mod:`.collision` (the same gain ``xi``): at
``d = d_i`` it allows ``v_impact + xi``, within ``d_c`` of the contact exactly ``v_impact``. A row at
full strength from ``d_i`` on would ask a link approaching at speed to brake to ``v_impact`` in one
step, which the acceleration limits may forbid; ramped, the approach speed falls with the
clearance. ``d_c = 2 v_impact dt`` is where the ramp ends: from ``d > d_c`` a link moving at the
allowed speed covers ``(v_impact + xi (d - d_c)/(d_i - d_c)) dt < d - d_c/2`` in one step (as
``xi dt < d_i - d_s``), so the step that makes the contact starts within ``d_c`` and moves at most
at ``v_impact`` (the factor 2 covers the curvature of the motion over one step).

It holds before the contact (so the contact happens at ``<= v_impact``) and during it (while the
link is inside the obstacle's nominal shape, ``d < 0``, it keeps pushing no faster). Moving away
or along the surface is free. The paper names this limitation and then only approximates it
through the reference velocities; here it is a hard row of the QP. Unlike the damper, no
clearance is kept: contact is allowed.

``d_i`` must exceed the distance a link point can travel in one period, or a contact can happen
between two steps without the row ever being active (:mod:`.clearance`). One row per (segment,
flexible obstacle) pair, always (inactive: ``h = +inf``), labelled
``"impact:<segment>/<obstacle id>"``; rows no joint can influence are inactive (as in
:mod:`.collision`). On with the option ``collision``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ..geometry.distance import Clearance
from ..robots.base import Robot
from ..state import StepState
from .clearance import ClearanceLimit, ClearanceParameters
from .collision import MIN_ROW_NORM, approach_row, obstacle_label, obstacle_pairs
from .registry import LimitEntry
from .rows import InequalityRows


def impact_rows(robot: Robot, q: FloatArray, pairs: Sequence[tuple[int, Clearance]],
                parameters: ClearanceParameters, dt: float) -> InequalityRows:
    """The impact-speed rows of the flexible ``(obstacle index, clearance)`` pairs."""
    d_i = parameters.influence_distance
    matrix = np.zeros((len(pairs), robot.dof))
    bound = np.full(len(pairs), np.inf)
    labels = []
    for row, (index, clearance) in enumerate(pairs):
        labels.append(f"impact:{obstacle_label(clearance, index)}")
        if clearance.distance >= d_i:
            continue
        coefficients = approach_row(robot, q, clearance)
        if np.linalg.norm(coefficients) < MIN_ROW_NORM:
            continue
        matrix[row] = coefficients
        limit = clearance.obstacle.max_impact_speed
        ramp_end = min(2.0 * limit * dt, 0.5 * d_i)
        ramp = parameters.damper_gain * max(clearance.distance - ramp_end, 0.0) / (d_i - ramp_end)
        bound[row] = limit + ramp
    return InequalityRows(matrix, bound, tuple(labels))


@dataclass(frozen=True)
class ImpactLimit(ClearanceLimit):
    """The impact-speed rows of every (segment, flexible obstacle) pair (module docstring)."""

    def compute_rows(self, state: StepState) -> InequalityRows:
        return impact_rows(state.robot, state.q,
                           obstacle_pairs(state, self.parameters, flexible=True),
                           self.parameters, state.dt)


def _build(values: Mapping[str, Any]) -> tuple[ImpactLimit, ...]:
    return (ImpactLimit(ClearanceParameters.from_values(values)),) if values["collision"] else ()


ENTRY = LimitEntry("impact", (), _build, order=20)
