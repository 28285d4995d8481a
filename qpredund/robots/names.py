"""Which of a robot's control points are the end-effector under another name, and which may carry
a reference.

A control point that coincides with the end-effector (same position and Jacobian at two generic
configurations, e.g. :class:`~qpredund.robots.PlanarArm`'s ``linkN``) is the end-effector's alias:
its velocity is the task, so it cannot carry a reference. Scenarios (:mod:`qpredund.scenario`) and
the service's server-side references (:mod:`qpredund.service.scene`) decide it here alike.
"""

from __future__ import annotations

import numpy as np

from .base import Robot
from .observability import generic_configurations


def ee_aliases(robot: Robot) -> tuple[str, ...]:
    """Control points other than ``ee`` that are the end-effector point (e.g. ``PlanarArm``'s ``linkN``).

    Decided by position and Jacobian at two generic configurations (mid-range and offset).
    """
    samples = generic_configurations(robot)
    candidates = [p for p in robot.control_points if p != robot.ee_point]
    same = {p: True for p in candidates}
    for q in samples:
        positions = robot.point_positions(q)
        jacobians = robot.point_jacobians(q)
        for p in candidates:
            same[p] = same[p] and bool(
                np.allclose(positions[p], positions[robot.ee_point], atol=1e-12)
                and np.allclose(jacobians[p], jacobians[robot.ee_point], atol=1e-12))
    return tuple(p for p in candidates if same[p])


def referencable_points(robot: Robot) -> tuple[str, ...]:
    """Points that may carry a reference: all but the end-effector and its aliases (as a scenario's
    default :attr:`~qpredund.scenario.Scenario.law_points`)."""
    aliases = set(ee_aliases(robot))
    return tuple(p for p in robot.control_points if p != robot.ee_point and p not in aliases)
