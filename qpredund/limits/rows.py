"""Inequality rows ``G qd <= h`` with one label each: the currency every constraint module pays in.

A row whose bound is ``+inf`` is *inactive* (an obstacle outside the influence distance, a limit
that is not tighter than the velocity bounds). Such rows are kept rather than dropped so that a
scene has the same number of rows at every step: the OSQP workspace is set up once per row count,
and a constant count keeps it (and its warm start) across steps. ``+inf`` rows cost nothing: the
solvers treat them as absent, the task-scale LP and the answer checks skip them, and they are never
reported active.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..arrays import FloatArray


@dataclass(frozen=True)
class InequalityRows:
    """``matrix qd <= bound``: ``matrix`` (k x dof, 1/1 or m/rad), ``bound`` (k,), one label per row.

    ``relaxation`` (k,), ``None`` for all zeros: how far each row widens per unit of the
    controller's acceleration relaxation ``sigma`` (``qddot_max dt`` on acceleration rows).
    """

    matrix: FloatArray
    bound: FloatArray
    labels: tuple[str, ...]
    relaxation: FloatArray | None = None

    def __post_init__(self) -> None:
        matrix = np.array(self.matrix, dtype=np.float64, copy=True)
        bound = np.array(self.bound, dtype=np.float64, copy=True).reshape(-1)
        if matrix.ndim != 2 or matrix.shape[0] != bound.size or len(self.labels) != bound.size:
            raise ValueError(  # a programming error inside qpredund, not an input error
                f"InequalityRows: matrix {matrix.shape}, bound {bound.shape}, "
                f"{len(self.labels)} labels do not agree")
        matrix.setflags(write=False)
        bound.setflags(write=False)
        object.__setattr__(self, "matrix", matrix)
        object.__setattr__(self, "bound", bound)
        object.__setattr__(self, "labels", tuple(self.labels))
        if self.relaxation is not None:
            relaxation = np.array(self.relaxation, dtype=np.float64, copy=True).reshape(-1)
            if relaxation.size != bound.size:
                raise ValueError(f"InequalityRows: relaxation {relaxation.shape} for {bound.size} rows")
            relaxation.setflags(write=False)
            object.__setattr__(self, "relaxation", relaxation)

    @classmethod
    def empty(cls, dof: int) -> InequalityRows:
        return cls(np.zeros((0, dof)), np.zeros(0), ())

    @property
    def count(self) -> int:
        return int(self.bound.size)

    @staticmethod
    def stack(parts: Sequence[InequalityRows], dof: int) -> InequalityRows:
        """All rows of ``parts``, in order."""
        parts = [part for part in parts if part.count]
        if not parts:
            return InequalityRows.empty(dof)
        relaxation = None
        if any(p.relaxation is not None for p in parts):
            relaxation = np.concatenate([np.zeros(p.count) if p.relaxation is None else p.relaxation
                                         for p in parts])
        return InequalityRows(np.vstack([p.matrix for p in parts]),
                              np.concatenate([p.bound for p in parts]),
                              tuple(label for p in parts for label in p.labels), relaxation)


def joint_bound_rows(kind: str, joint_names: Sequence[str], lower: FloatArray, upper: FloatArray,
                     outer_lower: FloatArray, outer_upper: FloatArray) -> InequalityRows:
    """Rows ``qd_j <= upper_j`` and ``-qd_j <= -lower_j``, labelled ``"<kind>:<joint>/upper|lower"``.

    A side is active only where it is strictly tighter than the enclosing interval
    ``[outer_lower, outer_upper]`` it was intersected with (rad/s); elsewhere its bound is ``+inf``.
    Two rows per joint always (upper first), so the row count does not depend on ``q``.
    """
    dof = len(joint_names)
    eye = np.eye(dof)
    upper_bound = np.where(upper < outer_upper, upper, np.inf)
    lower_bound = np.where(lower > outer_lower, -lower, np.inf)
    matrix = np.empty((2 * dof, dof))
    matrix[0::2] = eye
    matrix[1::2] = -eye
    bound = np.empty(2 * dof)
    bound[0::2] = upper_bound
    bound[1::2] = lower_bound
    labels = tuple(f"{kind}:{name}/{side}" for name in joint_names for side in ("upper", "lower"))
    return InequalityRows(matrix, bound, labels)
