"""Joint-velocity limits: the box ``qdot_min <= qd <= qdot_max`` (rad/s), the QP's variable bounds.

Unlike the other limits it gives no rows: its interval becomes ``lb``, ``ub`` of the QP (a binding
one is reported by joint in ``Result.active_bounds``), and every limit after it is intersected
with it, so velocity bounds win over position and acceleration limits. A side left ``None`` is the
robot's ``-qdot_max`` / ``+qdot_max`` times ``scale``; ``-inf`` / ``+inf`` entries leave a joint
unbounded on that side. The box is not a registry option: it is the request's ``qdot_min`` /
``qdot_max`` (or the served robot's limits), the scenario's ``[limits]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray, as_vector, as_weight
from ..errors import InvalidProblem
from ..state import StepState
from .base import Limit
from .rows import InequalityRows


@dataclass(frozen=True)
class VelocityLimit(Limit):
    """``qdot_min <= qd <= qdot_max``, rad/s (module docstring).

    Attributes:
        qdot_min, qdot_max: (dof,) bounds, rad/s; ``None`` = the robot's limit times ``scale``.
        scale: factor (> 0) on the robot's ``qdot_max`` for a side left ``None``.
    """

    qdot_min: FloatArray | None = None
    qdot_max: FloatArray | None = None
    scale: float = 1.0

    bounds_variables = True

    def __post_init__(self) -> None:
        if self.qdot_min is not None:
            object.__setattr__(self, "qdot_min", as_vector(self.qdot_min, "qdot_min",
                                                           allow="finite or -inf"))
        if self.qdot_max is not None:
            object.__setattr__(self, "qdot_max", as_vector(self.qdot_max, "qdot_max",
                                                           allow="finite or +inf"))
        scale = as_weight(self.scale, "velocity_scale")
        if scale <= 0.0:
            raise InvalidProblem(f"velocity_scale: must be > 0, got {scale!r}")
        object.__setattr__(self, "scale", scale)

    @classmethod
    def of(cls, qdot_min: ArrayLike | None, qdot_max: ArrayLike | None) -> VelocityLimit:
        """The box of explicit bounds, a side ``None`` unbounded (a raw problem's box)."""
        lower = None if qdot_min is None else np.asarray(qdot_min, dtype=np.float64)
        upper = None if qdot_max is None else np.asarray(qdot_max, dtype=np.float64)
        dof = next((b.size for b in (lower, upper) if b is not None), 0)
        return cls(np.full(dof, -np.inf) if lower is None else lower,
                   np.full(dof, np.inf) if upper is None else upper)

    def compute_rows(self, state: StepState) -> InequalityRows:
        return InequalityRows.empty(state.dof)

    def interval(self, state: StepState) -> tuple[FloatArray, FloatArray]:
        dof = state.dof
        limit = np.asarray(state.robot.qdot_max, dtype=np.float64) * self.scale
        lower = -limit if self.qdot_min is None else self.qdot_min
        upper = limit if self.qdot_max is None else self.qdot_max
        for name, bound in (("qdot_min", lower), ("qdot_max", upper)):
            if bound.shape != (dof,):
                raise InvalidProblem(f"{name}: has {bound.size} values, expected {dof}")
        crossed = np.flatnonzero(lower > upper)
        if crossed.size:
            j = int(crossed[0])
            raise InvalidProblem(
                f"qdot_min[{j}] = {float(lower[j])!r} > qdot_max[{j}] = {float(upper[j])!r}")
        if state.interval is None:
            return lower, upper
        return np.maximum(lower, state.lower), np.minimum(upper, state.upper)
