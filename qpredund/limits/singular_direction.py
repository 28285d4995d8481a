"""Near a rigid obstacle that blocks the task: a speed limit along the task's weak direction.

A velocity-damper row (:mod:`.collision`) ``g qd <= h`` with ``g = -n^T J_p`` (m/rad) bounds how
fast a link point approaches an obstacle. When ``g`` lies nearly in the row space of the
end-effector Jacobian ``J_n``, the row also blocks the task: what is left of ``J_n`` on the
joint velocities that do not approach, ``J_n P`` with ``P = I - g^T g / |g|^2``, has one singular
value ``sigma_c`` far below ``J_n``'s smallest ``sigma_n`` (at most one: removing one direction
lowers at most one singular value below ``sigma_n``). The largest feasible task scale ``s`` is then
reached by a joint velocity of ``s |Xd_n| / sigma_c`` along that direction's right singular vector
``v``, at a vertex of the velocity box; one period later the linearisation has turned, the next
step takes the opposite vertex, and the arm swings between its velocity limits while the
progress the linear model promised is the second-order error of each step (measured on
``configs/ur5_branch.toml``: 3083 jumps between opposite limits in 1200 steps, and the forearm
driven 8.8 mm inside ``d_s`` by the accumulated error; docs/one-qp.md, "The weak direction").

This limit bounds the speed along ``v`` the way selectively damped least squares (Buss and Kim
2005) clamps each singular component, as two rows::

    |v^T qd|  <=  beta = f sum_j |v_j| qdot_max_j,
    f = max(sigma_c / (r sigma_n), rho / z)        (rad/s; the row only while f < 1)

with ``rho = (d - d_s) / (d_i - d_s)`` the damper's normalised clearance (``h / xi``; negative
inside ``d_s``), ``r`` the ratio (``singular_ratio``, default 0.1) and ``z`` the zone
(``singular_zone``, default 0.3). ``sum_j |v_j| qdot_max_j`` is the largest ``|v^T qd|`` the
velocity box allows, so ``f = 1`` is where the rows start to bind, and ``beta`` grows continuously
from 0 to it both as ``sigma_c`` grows towards ``r sigma_n`` and as the link leaves the inner
``z`` of the damper's ramp: the rows appear and tighten without a jump. Along ``v`` the task then
gains at most ``sigma_c beta`` (m/s): a blocked task scales down smoothly to ``s`` near 0 instead
of buying a vanishing gain with the whole box, and the other directions, moving away from the
obstacle, and every answer away from obstacles (no damper row within ``z``) are untouched. The
core's semantics hold with these rows in the feasible set: the largest feasible ``s``, then the
optimum of cost (3).

Two rows per (segment, rigid obstacle) pair, always (``h = +inf`` while ``f >= 1``, ``J_n`` is
singular itself, or the pair has no damper row), labelled
``"singular:<segment>/<obstacle id>/+|-"``. On with the damper (option ``collision``);
``singular_ratio = 0`` turns it off. Not applied to self-collision or impact rows.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..problem import FloatArray
from ..state import StepState
from .clearance import ClearanceLimit, ClearanceParameters
from .collision import damper_rows, obstacle_label, obstacle_pairs
from .registry import LimitEntry, Option, number, parse_number
from .rows import InequalityRows

#: Below this fraction of ``J_n``'s largest singular value a singular value counts as zero.
RANK_TOLERANCE = 1e-9


def weak_direction(ee_jacobian: FloatArray, row: FloatArray) -> tuple[float, FloatArray] | None:
    """``(sigma_c / sigma_n, v)`` of the module docstring for the damper row ``row`` (dof,).

    From the ``m x m`` matrix ``J_n P J_n^T = J_n J_n^T - (J_n g)(J_n g)^T / |g|^2``: its smallest
    eigenvalue is ``sigma_c^2`` with eigenvector ``u``, and ``v = P J_n^T u / sigma_c`` (unit norm,
    orthogonal to ``g``). ``None`` when ``J_n`` is singular itself or ``J_n P`` loses a rank.
    """
    gram = ee_jacobian @ ee_jacobian.T
    task_values = np.linalg.eigvalsh(gram)
    if task_values[-1] <= 0.0 or task_values[0] <= RANK_TOLERANCE ** 2 * task_values[-1]:
        return None
    unit = row / np.linalg.norm(row)
    along = ee_jacobian @ unit
    values, vectors = np.linalg.eigh(gram - np.outer(along, along))
    if values[0] <= RANK_TOLERANCE ** 2 * task_values[-1]:
        return None
    u = vectors[:, 0]
    direction = ee_jacobian.T @ u
    direction -= unit * (unit @ direction)
    sigma_c = float(np.linalg.norm(direction))
    # eigh's sign is arbitrary: fix it (largest component positive) so that the rows' order, and
    # with it the vertex a solver picks on a flat cost, does not flip between nearby postures
    if direction[int(np.argmax(np.abs(direction)))] < 0.0:
        direction = -direction
    return sigma_c / float(np.sqrt(task_values[0])), direction / sigma_c


@dataclass(frozen=True)
class SingularDirectionLimit(ClearanceLimit):
    """The weak-direction rows of every (segment, rigid obstacle) pair (module docstring).

    Attributes (besides the shared :class:`~.clearance.ClearanceParameters`):
        ratio: ``r`` (> 0): the rows appear where ``sigma_c < r sigma_n``.
        zone: ``z`` in (0, 1]: ... and the link is within the inner ``z`` of the damper's ramp.
    """

    ratio: float = 1.0
    zone: float = 0.3

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "ratio", parse_number(self.ratio, "singular_ratio", positive=True))
        set_(self, "zone", parse_number(self.zone, "singular_zone", positive=True, maximum=1.0))

    def compute_rows(self, state: StepState) -> InequalityRows:
        robot = state.robot
        pairs = obstacle_pairs(state, self.parameters, flexible=False)
        dampers = damper_rows(robot, state.q, pairs, self.parameters)
        count = len(pairs)
        matrix = np.zeros((2 * count, robot.dof))
        bound = np.full(2 * count, np.inf)
        labels: list[str] = []
        speed_limit = np.abs(np.asarray(robot.qdot_max, dtype=np.float64))
        gain = self.parameters.damper_gain
        ee_jacobian: FloatArray | None = None
        for k, (index, clearance) in enumerate(pairs):
            label = f"singular:{obstacle_label(clearance, index)}"
            labels += [f"{label}/+", f"{label}/-"]
            proximity = dampers.bound[k] / gain           # rho = (d - d_s) / (d_i - d_s)
            if not proximity < self.zone:                  # also +inf: no damper row
                continue
            if ee_jacobian is None:
                ee_jacobian = state.ee_jacobian
            found = weak_direction(ee_jacobian, dampers.matrix[k])
            if found is None:
                continue
            relative, direction = found
            fraction = max(relative / self.ratio, proximity / self.zone, 0.0)
            if fraction >= 1.0:
                continue
            beta = fraction * float(np.abs(direction) @ speed_limit)
            matrix[2 * k], matrix[2 * k + 1] = direction, -direction
            bound[2 * k] = bound[2 * k + 1] = beta
        return InequalityRows(matrix, bound, tuple(labels))


def _build(values: Mapping[str, Any]) -> tuple[SingularDirectionLimit, ...]:
    if not values["collision"] or values["singular_ratio"] == 0.0:
        return ()
    return (SingularDirectionLimit(ClearanceParameters.from_values(values),
                                   values["singular_ratio"], values["singular_zone"]),)


ENTRY = LimitEntry("singular_direction", (
    Option("singular_ratio", "number", 1.0, number("singular_ratio"),
           "r: a speed limit along the task's weak direction where a damper row leaves the "
           "task less than r of its weakest singular value (0: off)"),
    Option("singular_zone", "number", 0.3, number("singular_zone", positive=True, maximum=1.0),
           "z in (0, 1]: ... within the inner z of the damper's ramp"),
), _build, order=11)
