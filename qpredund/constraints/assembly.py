"""Putting the limits' rows into a :class:`~qpredund.Problem` (the model-mode path of a request).

:func:`apply_constraints` appends, after any rows the problem already has, the rows of the
options' limits (:attr:`ConstraintOptions.limits`, built by :mod:`qpredund.limits.registry`) in
their registry order:

1. ``damper:<segment>/<obstacle>`` rows for every (link segment, rigid obstacle) pair
   (:mod:`qpredund.limits.collision`), and ``impact:<segment>/<obstacle>`` rows for every (link
   segment, flexible obstacle) pair (:mod:`qpredund.limits.impact`), in ``robot.segments``
   order, obstacle by obstacle; then ``self:<segment>/<segment>`` rows for the checked pairs of
   the arm's own segments when ``self_collision`` is on (:mod:`qpredund.limits.self_collision`);
2. ``position:<joint>/upper|lower`` rows (:mod:`qpredund.limits.position`);
3. ``acceleration:<joint>/upper|lower`` rows (:mod:`qpredund.limits.acceleration`).

The row count depends only on the robot, the obstacle list and which limits are on, never on
``q``; rows that do not bind by construction carry ``h = +inf`` (:mod:`qpredund.limits.rows`). The
joint-velocity box ``qdot_min <= qd <= qdot_max`` of the problem is left as it is: the position
and acceleration rows are the *intersected* intervals ``[lo, hi] subset [qdot_min, qdot_max]``,
active only where tighter than the interval they were intersected with, so that a binding limit
is reported by its label in ``Result.active_constraints`` (and a binding velocity bound by its
joint in ``active_bounds``). Every joint's interval is non-empty by construction (velocity bounds
win over position limits, both win over the acceleration limit); only collision rows, the task
and each other can conflict, and then the controller scales the end-effector speed or reports
``infeasible`` as without constraints.

The same QP comes from ``formulate(state, terms, limits)`` (:mod:`qpredund.formulation`) with the
problem's box as a :class:`~qpredund.limits.VelocityLimit` in front of the limits.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InvalidProblem
from ..geometry.obstacles import Obstacle
from ..limits import InequalityRows, assemble_limits
from ..problem import Problem
from ..robots.base import Robot, build_problem
from .options import ConstraintOptions


def constraint_rows(problem: Problem, robot: Robot, q: ArrayLike, obstacles: Iterable[Obstacle],
                    options: ConstraintOptions) -> InequalityRows:
    """The rows :func:`apply_constraints` adds (not including the problem's own)."""
    state = options.state(robot, q, tuple(obstacles))
    state = state.within(problem.lower_bounds(), problem.upper_bounds())
    return assemble_limits(state, options.limits)[2]


def apply_constraints(problem: Problem, robot: Robot, q: ArrayLike, obstacles: Iterable[Obstacle],
                      options: ConstraintOptions) -> Problem:
    """``problem`` with the constraint rows of ``options`` for ``robot`` at ``q`` (rad) appended.

    Raises:
        InvalidProblem: ``problem`` is not ``robot``'s (DoF), a malformed ``q``.
        InvalidScenario: an obstacle of the wrong dimension, ``qddot_max``/``qdot_previous`` of the
            wrong size.
    """
    if problem.dof != robot.dof:
        raise InvalidProblem(
            f"problem: has {problem.dof} joints but robot {robot.name!r} has {robot.dof}")
    rows = constraint_rows(problem, robot, q, obstacles, options)
    if not rows.count:
        return problem
    own = problem.inequality_count
    relaxation = rows.relaxation
    if own:
        assert problem.inequality_matrix is not None and problem.inequality_bound is not None
        labels = problem.inequality_labels or tuple(f"row{i}" for i in range(own))
        matrix = np.vstack([problem.inequality_matrix, rows.matrix])
        bound = np.concatenate([problem.inequality_bound, rows.bound])
        labels = labels + rows.labels
        if relaxation is not None or problem.inequality_relaxation is not None:
            relaxation = np.concatenate([
                np.zeros(own) if problem.inequality_relaxation is None
                else problem.inequality_relaxation,
                np.zeros(rows.count) if relaxation is None else relaxation])
    else:
        matrix, bound, labels = rows.matrix, rows.bound, rows.labels
    return replace(problem, inequality_matrix=matrix, inequality_bound=bound,
                   inequality_labels=labels, inequality_relaxation=relaxation)


def build_constrained_problem(robot: Robot, q: ArrayLike, references: Mapping[str, ArrayLike],
                              weights: Mapping[str, float], ee_velocity: ArrayLike,
                              obstacles: Iterable[Obstacle], options: ConstraintOptions,
                              **problem_options: Any) -> Problem:
    """:func:`~qpredund.robots.build_problem` followed by :func:`apply_constraints`.

    ``problem_options`` are ``build_problem``'s keywords (``qdot_min``, ``qdot_max``,
    ``ee_weight``, ``use_velocity_limits``).
    """
    problem = build_problem(robot, q, references, weights, ee_velocity, **problem_options)
    return apply_constraints(problem, robot, q, obstacles, options)
