"""Putting the constraint rows into a :class:`~qpredund.Problem`.

:func:`apply_constraints` appends, after any rows the problem already has, in this order:

1. ``damper:<segment>/<obstacle>`` rows for every (link segment, rigid obstacle) pair
   (:mod:`.collision`), and ``impact:<segment>/<obstacle>`` rows for every (link segment, flexible
   obstacle) pair (:mod:`.impact`), in ``robot.segments`` order, obstacle by obstacle;
   then ``self:<segment>/<segment>`` rows for the checked pairs of the arm's own segments when
   ``self_collision`` is on (:mod:`.self_collision`);
2. ``position:<joint>/upper|lower`` rows (:mod:`.position_limits`);
3. ``acceleration:<joint>/upper|lower`` rows (:mod:`.acceleration`).

The row count depends only on the robot, the obstacle list and which constraints are on, never on
``q``; rows that do not bind by construction carry ``h = +inf`` (:mod:`.rows`). The joint-velocity
box ``qdot_min <= qd <= qdot_max`` of the problem is left as it is: the position and acceleration
rows are the *intersected* intervals ``[lo, hi] subset [qdot_min, qdot_max]`` of those modules,
active only where tighter than the interval they were intersected with, so that a binding limit is
reported by its label in ``Result.active_constraints`` (and a binding velocity bound by its joint in
``active_bounds``). Every joint's interval is non-empty by construction (velocity bounds win over
position limits, both win over the acceleration limit); only collision rows, the task and each
other can conflict, and then the controller scales the end-effector speed or reports
``infeasible`` as without constraints.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InvalidProblem
from ..geometry.distance import clearances
from ..geometry.obstacles import Obstacle
from ..problem import Problem
from ..robots.base import Robot, build_problem, joint_positions
from .acceleration import acceleration_velocity_interval
from .collision import damper_rows
from .impact import impact_rows
from .options import ConstraintOptions
from .position_limits import position_velocity_interval
from .rows import InequalityRows, joint_bound_rows
from .self_collision import self_collision_pairs, self_collision_rows


def constraint_rows(problem: Problem, robot: Robot, q: ArrayLike, obstacles: Iterable[Obstacle],
                    options: ConstraintOptions) -> InequalityRows:
    """The rows :func:`apply_constraints` adds (not including the problem's own)."""
    q_checked = joint_positions(robot, q)
    obstacles = tuple(obstacles)
    dof = robot.dof
    parts = []
    if options.collision and obstacles:
        found = clearances(robot, q_checked, obstacles, options.link_radius, options.link_radii)
        indexed = [(k % len(obstacles), c) for k, c in enumerate(found)]
        parts.append(damper_rows(robot, q_checked, [p for p in indexed if not p[1].obstacle.flexible],
                                 options))
        parts.append(impact_rows(robot, q_checked, [p for p in indexed if p[1].obstacle.flexible],
                                 options))
    if options.self_collision:
        parts.append(self_collision_rows(robot, q_checked, self_collision_pairs(robot, options),
                                         options))
    velocity_lower, velocity_upper = problem.lower_bounds(), problem.upper_bounds()
    lower, upper = velocity_lower, velocity_upper
    if options.position_limits:
        lower, upper = position_velocity_interval(
            q_checked, np.asarray(robot.q_min), np.asarray(robot.q_max), velocity_lower,
            velocity_upper, dt=options.dt, gain=options.position_gain,
            recovery_fraction=options.recovery_fraction)
        parts.append(joint_bound_rows("position", robot.joint_names, lower, upper,
                                      velocity_lower, velocity_upper))
    qddot_max = options.per_joint("qddot_max", dof)
    if qddot_max is not None:
        previous = options.per_joint("qdot_previous", dof)
        previous = np.zeros(dof) if previous is None else previous
        acc_lower, acc_upper = acceleration_velocity_interval(previous, qddot_max, options.dt,
                                                              lower, upper)
        rows = joint_bound_rows("acceleration", robot.joint_names, acc_lower, acc_upper,
                                lower, upper)
        # sigma widens both sides of joint j by qddot_max_j dt (0 where there is no limit).
        with np.errstate(invalid="ignore"):
            widening = np.where(np.isfinite(qddot_max), qddot_max * options.dt, 0.0)
        parts.append(replace(rows, relaxation=np.repeat(widening, 2)))
    return InequalityRows.stack(parts, dof)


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
        assert problem.inequality_matrix is not None  # own rows: a matrix and its bound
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
