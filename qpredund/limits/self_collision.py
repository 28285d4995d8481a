"""Self-collision: a velocity damper between pairs of the arm's own link segments.

For segments ``A`` and ``B`` (capsules of radii ``r_A``, ``r_B`` about them, m) with closest points
``x`` on ``A`` and ``y`` on ``B``, the clearance is ``d = |x - y| - r_A - r_B`` and the unit normal
``n = (x - y) / |x - y|`` points from ``B`` to ``A``. Both points move:
``dd/dt = n^T (J_A(x) - J_B(y)) qd`` (m/s), ``J_A(x)`` the Jacobian of ``x`` fixed to ``A``'s body.
Within the influence distance ``d_i`` the damper of :mod:`.collision` bounds the approach::

    -n^T (J_A(x) - J_B(y)) qd  <=  xi (d - d_s) / (d_i - d_s)       for d < d_i      (m/s)

with the same ``d_i``, ``d_s``, ``xi`` as the obstacle rows. One row per checked pair, always
(``h = +inf`` when inactive), labelled ``"self:<A>/<B>"``. Where the two axes meet (``x = y``,
already in collision) there is no normal and the row is inactive at that step. For an arm loaded
with its collision geometry in exact mode, ``d``, ``x``, ``y`` and ``n`` are coal's, between the two
segments' collision objects (the radii inflating them), where both segments carry geometry.

Which pairs are checked (:func:`self_collision_pairs`), as an SRDF's disabled pairs would filter
them: not two consecutive segments (they share a joint, so their capsules always touch), not a pair
the robot declares disabled (``Robot.disabled_collision_pairs``, e.g. read from the vendor's SRDF),
and not a pair already closer than ``d_s`` at the robot's reference posture (``q = 0`` clipped into
the limits), the SRDF's "Default" reason: such capsules overlap by construction of the capsule model
and their row would demand a separation the arm cannot give. On with the option ``self_collision``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ..geometry.distance import DEGENERATE_DISTANCE, closest_points_between_segments, segment_radius
from ..robots.base import Robot
from ..state import StepState
from .clearance import ClearanceLimit, ClearanceParameters
from .collision import MIN_ROW_NORM
from .registry import LimitEntry, Option, flag
from .rows import InequalityRows

Segment = tuple[str, FloatArray, FloatArray]


def pair_clearance(robot: Robot, q: FloatArray, a: Segment, b: Segment,
                   parameters: ClearanceParameters, indices: tuple[int, int] | None = None
                   ) -> tuple[float, FloatArray, FloatArray, FloatArray | None]:
    """``(d, x, y, n)`` of segments ``a`` and ``b`` (``n`` None where ``x = y``: no direction).

    For a robot with collision geometry in exact mode, and ``indices`` (the two segments' indices),
    the distance is between their geometry (coal), the radii inflating it.
    """
    (name_a, start_a, end_a), (name_b, start_b, end_b) = a, b
    radii = [segment_radius(robot, name, parameters.link_radius, parameters.link_radii)
             for name in (name_a, name_b)]
    exact = getattr(robot, "exact_pair", None)
    found = None if exact is None or indices is None else exact(q, *indices)
    if found is not None:
        distance, x, y, normal = found
        return distance - radii[0] - radii[1], x, y, normal
    s, t = closest_points_between_segments(start_a, end_a, start_b, end_b)
    x = start_a + s * (end_a - start_a)
    y = start_b + t * (end_b - start_b)
    gap = float(np.linalg.norm(x - y))
    normal = (x - y) / gap if gap > DEGENERATE_DISTANCE else None
    return gap - radii[0] - radii[1], x, y, normal


def self_collision_pairs(robot: Robot, parameters: ClearanceParameters
                         ) -> tuple[tuple[int, int], ...]:
    """Index pairs ``(i, j)``, ``i < j``, of ``robot.segments`` checked (module docstring)."""
    reference = np.clip(np.zeros(robot.dof), robot.q_min, robot.q_max)
    segments = robot.segments(reference)
    disabled = {frozenset(pair) for pair in getattr(robot, "disabled_collision_pairs", ())}
    pairs = []
    for i in range(len(segments)):
        for j in range(i + 2, len(segments)):
            if frozenset((segments[i][0], segments[j][0])) in disabled:
                continue
            distance, _, _, _ = pair_clearance(robot, reference, segments[i], segments[j],
                                               parameters, (i, j))
            if distance > parameters.safety_distance:
                pairs.append((i, j))
    return tuple(pairs)


def self_collision_rows(robot: Robot, q: FloatArray, pairs: tuple[tuple[int, int], ...],
                        parameters: ClearanceParameters,
                        segments: list[Segment] | None = None) -> InequalityRows:
    """The damper rows of the segment ``pairs`` at ``q`` (module docstring)."""
    d_i, d_s, xi = parameters.influence_distance, parameters.safety_distance, parameters.damper_gain
    segments = robot.segments(q) if segments is None else segments
    matrix = np.zeros((len(pairs), robot.dof))
    bound = np.full(len(pairs), np.inf)
    labels = []
    for row, (i, j) in enumerate(pairs):
        a, b = segments[i], segments[j]
        labels.append(f"self:{a[0]}/{b[0]}")
        distance, x, y, normal = pair_clearance(robot, q, a, b, parameters, (i, j))
        if distance >= d_i or normal is None:
            continue
        relative = (robot.segment_point_jacobian(q, a[0], x)
                    - robot.segment_point_jacobian(q, b[0], y))
        coefficients = -(normal @ relative)
        if np.linalg.norm(coefficients) < MIN_ROW_NORM:
            continue
        matrix[row] = coefficients
        bound[row] = xi * (distance - d_s) / (d_i - d_s)
    return InequalityRows(matrix, bound, tuple(labels))


def self_clearances(robot: Robot, q: FloatArray, parameters: ClearanceParameters
                    ) -> Mapping[str, float]:
    """``"<A>/<B>"`` -> clearance (m) of every checked pair at ``q`` (for traces and tests)."""
    segments = robot.segments(q)
    return {f"{segments[i][0]}/{segments[j][0]}":
            pair_clearance(robot, q, segments[i], segments[j], parameters, (i, j))[0]
            for i, j in self_collision_pairs(robot, parameters)}


@dataclass(frozen=True)
class SelfCollisionLimit(ClearanceLimit):
    """The damper rows of the arm's checked segment pairs (module docstring).

    The pairs depend only on the robot and the parameters (they are chosen at the reference
    posture), so they are chosen once per robot and kept with the limit: choosing them took
    1.0 of the 1.6 ms a step's rows cost on the Panda.
    """

    #: ``id(robot) -> (robot, pairs)``; the robot is held so that its ``id`` is not reused.
    _pairs: dict[int, tuple[Robot, tuple[tuple[int, int], ...]]] = field(
        default_factory=dict, init=False, repr=False, compare=False)

    def pairs(self, robot: Robot) -> tuple[tuple[int, int], ...]:
        """:func:`self_collision_pairs` of ``robot``, chosen once."""
        kept = self._pairs.get(id(robot))
        if kept is None or kept[0] is not robot:
            kept = self._pairs[id(robot)] = (robot, self_collision_pairs(robot, self.parameters))
        return kept[1]

    def compute_rows(self, state: StepState) -> InequalityRows:
        return self_collision_rows(state.robot, state.q, self.pairs(state.robot),
                                   self.parameters, state.segments)


def _build(values: Mapping[str, Any]) -> tuple[SelfCollisionLimit, ...]:
    if not values["self_collision"]:
        return ()
    return (SelfCollisionLimit(ClearanceParameters.from_values(values)),)


ENTRY = LimitEntry("self_collision", (
    Option("self_collision", "flag", False, flag("self_collision"),
           "damper rows between pairs of the arm's own link segments"),
), _build, order=30)
