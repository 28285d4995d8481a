"""Is a target reachable with a safety distance? The best clearance of a posture at the target.

A local controller (the QP of one step, or Eq. (21)) cannot reach a target whose every nearby
posture brings a link closer to a rigid obstacle than the safety distance ``d_s``: the damper rows
(:mod:`qpredund.limits.collision`) stop the arm short of it, as they must. This module decides
that by kinematics alone, before or after any controller run::

    c* = max_{q, t} t   s.t.   ee(q) = x_target,   c_k(q) >= t  (every segment, rigid obstacle),
                               max(q_min, q_0 - R) <= q <= min(q_max, q_0 + R)

with ``ee(q)`` the end-effector position (the first ``workspace_dim`` entries of
:meth:`~qpredund.robots.Robot.ee_pose`), ``c_k`` the link-obstacle clearances (m, links as capsules
of the run's radii) and ``R`` (rad) the neighbourhood of the start posture ``q_0`` a local
controller explores. SLSQP (``scipy.optimize``, finite-difference gradients) from ``q_0`` and
``seeds`` further points drawn in the box with a fixed seed: deterministic, and a lower bound on
``c*`` (a local method may miss the best posture; more seeds tighten it). ``c* < d_s`` then says:
no posture within ``R`` of the start holds the safety distance at the target (up to that bound).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .arrays import FloatArray
from .geometry.distance import clearances
from .geometry.obstacles import Obstacle
from .robots.base import Robot

#: How far a posture at the target may lie from the start, rad (per joint).
DEFAULT_RADIUS = 1.0
#: Starting points besides ``q_0``.
DEFAULT_SEEDS = 12
#: An end-effector within this of the target counts as at it, m.
TARGET_TOLERANCE = 1e-6


@dataclass(frozen=True)
class TargetClearance:
    """The best posture found at the target: ``clearance`` (m, the smallest link-obstacle
    clearance of ``q``; ``-inf`` when no start converged onto the target) and ``q`` (rad)."""

    clearance: float
    q: FloatArray | None
    radius: float
    seeds: int


def best_clearance_at(robot: Robot, target: ArrayLike, obstacles: Sequence[Obstacle],
                      q_start: ArrayLike, *, radius: float = DEFAULT_RADIUS,
                      seeds: int = DEFAULT_SEEDS, link_radius: float = 0.0,
                      link_radii: Mapping[str, float] | None = None) -> TargetClearance:
    """``c*`` of the module docstring over the rigid ``obstacles`` (``inf`` without any)."""
    from scipy.optimize import minimize

    rigid = [o for o in obstacles if not o.flexible]
    q0 = np.asarray(q_start, dtype=np.float64)
    if not rigid:
        return TargetClearance(np.inf, q0.copy(), radius, seeds)
    goal = np.asarray(target, dtype=np.float64)[:robot.workspace_dim]
    lower = np.maximum(np.asarray(robot.q_min, dtype=np.float64), q0 - radius)
    upper = np.minimum(np.asarray(robot.q_max, dtype=np.float64), q0 + radius)
    radii = dict(link_radii or {})

    def clearance(q: FloatArray) -> FloatArray:
        return np.array([c.distance for c in clearances(robot, q, rigid, link_radius, radii)])

    def at_target(x: FloatArray) -> FloatArray:
        return np.asarray(robot.ee_pose(x[:-1]), dtype=np.float64)[:goal.size] - goal

    constraints = [{"type": "eq", "fun": at_target},
                   {"type": "ineq", "fun": lambda x: clearance(x[:-1]) - x[-1]}]
    bounds = [*zip(lower, upper), (None, None)]
    rng = np.random.default_rng(0)
    starts = [np.clip(q0, lower, upper)] + [rng.uniform(lower, upper) for _ in range(seeds)]
    best, best_q = -np.inf, None
    for start in starts:
        x0 = np.append(start, clearance(start).min())
        found = minimize(lambda x: -x[-1], x0, method="SLSQP", bounds=bounds,
                         constraints=constraints, options={"maxiter": 200, "ftol": 1e-10})
        q = np.clip(found.x[:-1], lower, upper)
        if np.linalg.norm(at_target(np.append(q, 0.0))) > TARGET_TOLERANCE:
            continue
        value = float(clearance(q).min())
        if value > best:
            best, best_q = value, q
    return TargetClearance(best, best_q, radius, seeds)
