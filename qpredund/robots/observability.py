"""Which joints no control point sees: the structural reason for a singular ``Sigma1^``.

Cost (3) with the ``k_n`` term has the Hessian (paper, Eqs. (9), (15))::

    Sigma1^ = sum_{i<n} 2 k_i J_i' J_i + 2 k_n J_n' J_n                         [m^2/rad^2]

Its diagonal entry ``j`` is ``sum 2 k_i |J_i[:, j]|^2 + 2 k_n |J_n[:, j]|^2``, so a joint whose
column is zero in every Jacobian that enters it (every control point used, and the end-effector task)
makes ``Sigma1^`` singular: nothing in the cost or the task moves when that joint turns, and Eq. (21)
and the other ``Sigma1^`` closed forms answer ``singular`` on every step. On a stock UR5 that joint
is ``wrist_3_joint``: ``wrist_3_link``, ``ee_link`` and ``tool0`` all lie on its axis (a position
task sees no rotation about it). The fix is a control point off that joint's axis (a finger or tool
tip); the QP still answers because its bounds keep the free joint finite.

:func:`unseen_joints` decides it from a robot at given configurations (default two generic ones, so
a joint that is unseen only at a singular configuration is not reported); :func:`zero_columns` from
a matrix (the controller's ``Sigma1^``), for the ``singular`` message.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray
from ..errors import InvalidProblem
from .base import Robot


class WeightedRows(Protocol):
    """A term's rows as :func:`unseen_terms_joints` reads them (a :class:`~qpredund.problem.Term`)."""

    @property
    def jacobian(self) -> FloatArray: ...
    @property
    def weight(self) -> float: ...

#: A column whose largest entry is below this fraction of the largest entry of all Jacobians
#: (m/rad, relative) counts as zero: Pinocchio leaves ~1e-17 where the exact value is 0.
ZERO_COLUMN_TOLERANCE = 1e-10

#: What to do about an unseen joint, quoted by every message that names one.
FIX = "add a control point off their axes (a tool tip or finger frame) so that Sigma1^ is positive definite"


def generic_configurations(robot: Robot) -> tuple[FloatArray, FloatArray]:
    """Two configurations away from the usual singular ones (mid-range, offset both ways), rad."""
    low = np.where(np.isfinite(robot.q_min), robot.q_min, -math.pi)
    high = np.where(np.isfinite(robot.q_max), robot.q_max, math.pi)
    mid = 0.5 * (low + high)
    return mid + 0.3137 * (high - mid), mid - 0.2718 * (high - mid)


def zero_columns(matrix: ArrayLike, tolerance: float = ZERO_COLUMN_TOLERANCE) -> tuple[int, ...]:
    """Indices of the columns of ``matrix`` whose entries are all below ``tolerance`` times its
    largest entry (all columns of a zero matrix)."""
    array = np.abs(np.asarray(matrix, dtype=np.float64))
    if array.size == 0:
        return ()
    scale = float(array.max())
    return tuple(int(j) for j in np.flatnonzero(array.max(axis=0) <= tolerance * scale))


def unseen_joints(robot: Robot, q: ArrayLike | Iterable[ArrayLike] | None = None,
                  points: Sequence[str] | None = None) -> tuple[str, ...]:
    """Names of the joints whose column is zero in every Jacobian of cost (3) and its task.

    Args:
        robot: the model.
        q: one configuration (dof,), rad, or several; a joint is reported when it is unseen at every
            one of them. Default :func:`generic_configurations`.
        points: the control points whose terms enter the cost (default every control point); the
            end-effector task ``robot.ee_jacobian`` always counts (a pose task sees every rotation).

    Raises:
        InvalidProblem: an unknown point name or a malformed ``q``.
    """
    configurations = _configurations(robot, q)
    names = tuple(robot.control_points if points is None else points)
    unknown = [p for p in names if p not in robot.control_points]
    if unknown:
        raise InvalidProblem(f"points: unknown control point {unknown[0]!r} of robot {robot.name!r} "
                             f"(known: {', '.join(robot.control_points)})")
    unseen = set(range(robot.dof))
    for configuration in configurations:
        jacobians = robot.point_jacobians(configuration)
        stacked = np.vstack([robot.ee_jacobian(configuration)] + [jacobians[p] for p in names])
        unseen &= set(zero_columns(stacked))
    return tuple(robot.joint_names[j] for j in sorted(unseen))


def unseen_terms_joints(ee_jacobian: FloatArray, terms: Sequence[WeightedRows],
                        joint_names: Sequence[str]) -> tuple[str, ...]:
    """Names of the joints whose column is zero in every weighted term and in the task ``J_n``
    (the diagonal of ``Sigma1^`` is zero there)."""
    stacked = np.vstack([ee_jacobian] + [term.jacobian for term in terms if term.weight > 0.0])
    return tuple(joint_names[j] for j in zero_columns(stacked))


def describe_unseen(names: Sequence[str]) -> str:
    """The sentence a message adds about unseen joints (empty for none)."""
    if not names:
        return ""
    return (f"no control point sees joint(s) {', '.join(names)} (their Jacobian columns are zero, "
            f"so Sigma1^ is singular and the closed forms answer singular): {FIX}")


def _configurations(robot: Robot, q: ArrayLike | Iterable[ArrayLike] | None) -> list[FloatArray]:
    if q is None:
        return list(generic_configurations(robot))
    array = np.asarray(q, dtype=np.float64)
    return [array] if array.ndim == 1 else list(array)


__all__ = ["FIX", "ZERO_COLUMN_TOLERANCE", "describe_unseen", "generic_configurations",
           "unseen_joints", "unseen_terms_joints", "zero_columns"]
