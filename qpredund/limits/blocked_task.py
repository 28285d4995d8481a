"""Near a rigid obstacle that blocks the task: the task's progress the damper leaves, and no more.

A velocity-damper row (:mod:`.collision`) ``g qd <= h`` with ``g = -n^T J_p`` (m/rad) bounds how
fast a link point approaches an obstacle. When ``g`` lies nearly in the row space of the
end-effector Jacobian ``J_n``, the row also blocks the task: what is left of ``J_n`` on the joint
velocities that do not approach, ``J_n P`` with ``P = I - g^T g / |g|^2``, has one singular value
``sigma_c`` far below ``J_n``'s smallest ``sigma_n`` (at most one: removing one direction lowers at
most one singular value below ``sigma_n``), with left and right singular vectors ``u`` (task
space) and ``v`` (joint space, ``v ⊥ g``). The largest feasible task scale ``s`` is then reached by
a joint velocity of ``s |u^T Xd_n| / sigma_c`` along ``v``, at a vertex of the velocity box; one
period later the linearisation has turned, the next step takes the opposite vertex, and the arm
swings between its velocity limits while the progress the linear model promised is the
second-order error of each step (``configs/ur5_branch.toml`` without this limit: 3083 jumps
between opposite velocity limits in 1200 steps, and the forearm driven 8.8 mm inside ``d_s`` by
the accumulated error; docs/one-qp.md, "A task blocked by an obstacle").

The end-effector velocity along ``u`` splits into the approach part and the weak part,
``u^T J_n qd = a (e^T qd) + sigma_c (v^T qd)`` with ``e = g / |g|`` and ``a = u^T J_n e``; orient
``u`` (and with it ``v``) so that ``a >= 0``, the side that approaching the obstacle serves. The
damper bounds the first part by ``a h / |g|``. This limit bounds the second the way selectively
damped least squares (Buss and Kim 2005) clamps a singular component, ``v^T qd <= beta``, and
states the sum as one row on the task's own velocity::

    (u^T J_n) qd  <=  a max(h, 0) / |g|  +  sigma_c beta                              (m/s)
    beta = f sum_j |v_j| qdot_max_j,   f = max(sigma_c / (r sigma_n), rho / z)     (rad/s)

present while ``f < 1``, with ``rho = (d - d_s) / (d_i - d_s)`` the damper's normalised clearance
(``h / xi``; negative inside ``d_s``), ``r`` the ratio (``blocked_ratio``, default 1) and ``z`` the
zone (``blocked_zone``, default 0.3). ``sum_j |v_j| qdot_max_j`` is the largest ``v^T qd`` the
velocity box allows, so at ``f = 1`` the row allows what the damper and the box allow already, and
the bound shrinks continuously as ``sigma_c`` falls below ``r sigma_n`` and as the link enters the
inner ``z`` of the damper's ramp: at ``d_s`` the task may progress along ``u`` at most
``sigma_c^2 / (r sigma_n)`` times the box's speed. With ``J_n qd = s Xd_n`` the row is the bound
``s (u^T Xd_n) <= ...`` on the task scale, which is how the controller's QP poses it
(:func:`~qpredund.formulation.task_space_rows`; on ``qd`` it would be linearly dependent on the
equality rows, and ProxQP failed on 718 of 1200 steps of ``ur5_branch`` with it): a blocked task
scales down smoothly to ``s`` near 0, and the cost (3) chooses ``qd`` at that scale, instead of
buying a vanishing gain with the whole box. A row on ``v`` itself (``v^T qd <= beta``) was
tried first: ``v``, ``g`` and the rows of ``J_n`` are linearly dependent, and DAQP declared a
feasible hold-still step of the stuck UR5 infeasible. Moving away from the obstacle, the task's
``-u`` (served by moving away), the other task directions and every answer away from obstacles
(no damper row within ``z``) are untouched; the core's semantics hold with the row in the feasible
set: the largest feasible ``s``, then the optimum of cost (3).

One row per (segment, rigid obstacle) pair, always (``h = +inf`` while ``f >= 1``, where ``J_n`` is
(nearly) singular itself, or the pair has no damper row), labelled
``"blocked:<segment>/<obstacle id>"``. On with the damper (option ``collision``);
``blocked_ratio = 0`` turns it off. Not applied to self-collision or impact rows.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ..state import StepState
from .clearance import ClearanceLimit, ClearanceParameters
from .collision import state_damper_rows
from .registry import LimitEntry, Option, number, parse_number
from .rows import InequalityRows

#: ``J_n`` counts as singular itself (no blocked direction is defined) when its smallest singular
#: value is below this fraction of its largest: the smallest eigenvector of ``J_n P J_n^T`` is then
#: not separated from the next.
TASK_CONDITION = 1e-6
#: A weak singular value ``sigma_c`` below this fraction of ``J_n``'s largest is zero: the row
#: blocks the task direction ``u`` entirely, and no weak joint direction ``v`` is left.
RANK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class BlockedDirection:
    """What a damper row ``g`` leaves of the task ``J_n`` (module docstring).

    Attributes:
        relative: ``sigma_c / sigma_n``.
        sigma: ``sigma_c``, m/rad.
        task_direction: ``u`` (task space, unit), oriented so that ``approach >= 0``.
        joint_direction: ``v`` (joint space, unit, orthogonal to ``g``; ``J_n v = sigma_c u``).
        approach: ``a = u^T J_n g / |g|``, m/rad.
    """

    relative: float
    sigma: float
    task_direction: FloatArray
    joint_direction: FloatArray
    approach: float


def blocked_direction(ee_jacobian: FloatArray, row: FloatArray) -> BlockedDirection | None:
    """The :class:`BlockedDirection` of the damper row ``row`` (dof,) for the task ``ee_jacobian``.

    From the ``m x m`` matrix ``J_n P J_n^T = J_n J_n^T - (J_n e)(J_n e)^T``: its smallest
    eigenvalue is ``sigma_c^2`` with eigenvector ``u``, and ``v = P J_n^T u / sigma_c``. Where the
    row takes the direction ``u`` wholly (``sigma_c`` below :data:`RANK_TOLERANCE`), ``sigma_c``
    and ``v`` are zero. ``None`` when ``J_n`` is (nearly) singular itself
    (:data:`TASK_CONDITION`).
    """
    gram = ee_jacobian @ ee_jacobian.T
    task_values = np.linalg.eigvalsh(gram)
    if not task_values[-1] > 0.0 or task_values[0] <= TASK_CONDITION ** 2 * task_values[-1]:
        return None
    unit = row / np.linalg.norm(row)
    along = ee_jacobian @ unit
    _, vectors = np.linalg.eigh(gram - np.outer(along, along))
    u = vectors[:, 0]
    approach = float(u @ along)
    if approach < 0.0:
        u, approach = -u, -approach
    direction = ee_jacobian.T @ u
    direction -= unit * (unit @ direction)
    sigma = float(np.linalg.norm(direction))
    if sigma <= RANK_TOLERANCE * float(np.sqrt(task_values[-1])):
        return BlockedDirection(0.0, 0.0, u, np.zeros_like(direction), approach)
    return BlockedDirection(sigma / float(np.sqrt(task_values[0])), sigma, u, direction / sigma,
                            approach)


@dataclass(frozen=True)
class BlockedTaskLimit(ClearanceLimit):
    """The blocked-task rows of every (segment, rigid obstacle) pair (module docstring).

    Attributes (besides the shared :class:`~.clearance.ClearanceParameters`):
        ratio: ``r`` (> 0): the row appears where ``sigma_c < r sigma_n``.
        zone: ``z`` in (0, 1]: ... and the link is within the inner ``z`` of the damper's ramp.
    """

    ratio: float = 1.0
    zone: float = 0.3

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "ratio", parse_number(self.ratio, "blocked_ratio", positive=True))
        set_(self, "zone", parse_number(self.zone, "blocked_zone", positive=True, maximum=1.0))

    def compute_rows(self, state: StepState) -> InequalityRows:
        dampers = state_damper_rows(state, self.parameters)
        matrix = np.zeros_like(dampers.matrix)
        bound = np.full(dampers.count, np.inf)
        speed_limit = np.asarray(state.robot.qdot_max, dtype=np.float64)   # finite, > 0 (Robot)
        gain = self.parameters.damper_gain
        ee_jacobian: FloatArray | None = None
        for k in range(dampers.count):
            proximity = float(dampers.bound[k]) / gain   # rho = (d - d_s) / (d_i - d_s)
            if not proximity < self.zone:            # also +inf: no damper row
                continue
            if ee_jacobian is None:
                ee_jacobian = state.ee_jacobian
            found = blocked_direction(ee_jacobian, dampers.matrix[k])
            if found is None:
                continue
            fraction = max(found.relative / self.ratio, proximity / self.zone, 0.0)
            if fraction >= 1.0:
                continue
            beta = fraction * float(np.abs(found.joint_direction) @ speed_limit)
            allowed = max(float(dampers.bound[k]), 0.0) / float(np.linalg.norm(dampers.matrix[k]))
            matrix[k] = found.task_direction @ ee_jacobian
            bound[k] = found.approach * allowed + found.sigma * beta
        labels = tuple(f"blocked:{label.removeprefix('damper:')}" for label in dampers.labels)
        return InequalityRows(matrix, bound, labels)


def _build(values: Mapping[str, Any]) -> tuple[BlockedTaskLimit, ...]:
    if not values["collision"] or values["blocked_ratio"] == 0.0:
        return ()
    return (BlockedTaskLimit(ClearanceParameters.from_values(values), values["blocked_ratio"],
                             values["blocked_zone"]),)


ENTRY = LimitEntry("blocked_task", (
    Option("blocked_ratio", "number", 1.0, number("blocked_ratio"),
           "r: where a damper row leaves the task less than r of its weakest singular value, "
           "the task's progress it leaves and no more (0: off)"),
    Option("blocked_zone", "number", 0.3, number("blocked_zone", positive=True, maximum=1.0),
           "z in (0, 1]: ... within the inner z of the damper's ramp"),
), _build, order=11)
