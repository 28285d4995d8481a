"""Planar serial arm of revolute joints with analytic kinematics (the paper's simulation robot).

Joint ``j`` (1-based) sits at the end of link ``j-1`` (joint 1 at the origin) and rotates about the
plane's normal; ``phi_j = q_1 + ... + q_j`` is the absolute angle of link ``j`` (rad) and ``l_j`` its
length (m). The end of link ``k`` is

    p_k = sum_{j<=k} l_j (cos phi_j, sin phi_j)                                   [m]

and its linear-velocity Jacobian (the ``J_k`` of the paper's Eq. (2)), column ``i``:

    dp_k/dq_i = perp(p_k - p_{i-1})   for i <= k,   0 for i > k,   perp(x, y) = (-y, x)   [m/rad]

so ``J_1``, ..., ``J_{n-1}`` have zero trailing columns (why ``Sigma1`` of Eq. (9) is singular). Any
world point ``x`` fixed to link ``k`` moves with the same formula, ``p_k`` replaced by ``x``.

Control points: ``link1`` ... ``linkN`` at each link's end, and ``ee`` = ``linkN``. Segments: link
``k`` runs from ``p_{k-1}`` (``p_0`` = origin) to ``p_k`` and is named ``link<k>``.

The paper's arm is ``PlanarArm([1, 1, 1])`` (unit links); its start ``theta0 = (pi, -pi/2, 0)`` puts
the end-effector at (-1, 2).
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import MAX_DOF, FloatArray
from ..errors import InvalidProblem, InvalidScenario
from .base import EE_POINT, joint_limits, joint_positions, workspace_point

#: Default position limit, rad: one full turn either way. The paper states no limits; this keeps
#: theta0 = (pi, -pi/2, 0) well inside while still bounding the QP's position-limit rows.
DEFAULT_Q_LIMIT = 2.0 * np.pi
#: Default symmetric velocity limit, rad/s. The paper states none; 1 rad/s moves the tip of the
#: unit 3-link arm at up to 3 m/s, ample for its simulated paths, and is small enough to bind when
#: the reference velocities are large (the case Figs. 6-7 probe).
DEFAULT_QDOT_LIMIT = 1.0


def _per_joint(value: Any, dof: int) -> Any:
    """A scalar limit repeated for each of ``dof`` joints; a sequence unchanged (checked later)."""
    return [value] * dof if np.ndim(value) == 0 else value


def _perp(vectors: FloatArray) -> FloatArray:
    """Rotate planar vectors (..., 2) by +90 degrees: (x, y) -> (-y, x)."""
    return np.stack([-vectors[..., 1], vectors[..., 0]], axis=-1)


# init=False: the constructor takes limits as scalars, sequences or None, the fields hold (N,) arrays.
@dataclass(frozen=True, eq=False, init=False)
class PlanarArm:
    """Planar arm of ``len(link_lengths)`` revolute joints, base at the origin.

    Args:
        link_lengths: ``l_1 .. l_N`` > 0, m.
        q_min, q_max: position limits, rad (scalar or (N,)); default ``-/+ DEFAULT_Q_LIMIT``.
        qdot_max: symmetric velocity limit, rad/s (scalar or (N,)); default ``DEFAULT_QDOT_LIMIT``.
        name: the robot's name.

    Raises:
        InvalidScenario: no links, a non-finite or non-positive length, inconsistent limits.
    """

    link_lengths: FloatArray
    q_min: FloatArray
    q_max: FloatArray
    qdot_max: FloatArray
    name: str
    dof: int = field(init=False)
    joint_names: tuple[str, ...] = field(init=False)
    control_points: tuple[str, ...] = field(init=False)
    ee_point: str = field(init=False, default=EE_POINT)
    ee_task_size: int = field(init=False, default=2)
    workspace_dim: int = field(init=False, default=2)
    link_names: tuple[str, ...] = field(init=False)

    def __init__(self, link_lengths: Sequence[float] | FloatArray, q_min: ArrayLike | None = None,
                 q_max: ArrayLike | None = None, qdot_max: ArrayLike | None = None,
                 name: str = "planar") -> None:
        lengths = self._checked_lengths(link_lengths, name)
        dof = int(lengths.size)
        lower, upper, speed = joint_limits(
            _per_joint(-DEFAULT_Q_LIMIT if q_min is None else q_min, dof),
            _per_joint(DEFAULT_Q_LIMIT if q_max is None else q_max, dof),
            _per_joint(DEFAULT_QDOT_LIMIT if qdot_max is None else qdot_max, dof),
            dof=dof, owner=f"robot {name!r}")
        links = tuple(f"link{k}" for k in range(1, dof + 1))
        for attribute, value in (
                ("link_lengths", lengths), ("q_min", lower), ("q_max", upper),
                ("qdot_max", speed), ("dof", dof),
                ("joint_names", tuple(f"joint{k}" for k in range(1, dof + 1))),
                ("link_names", links), ("control_points", links + (EE_POINT,)),
                ("name", str(name))):
            object.__setattr__(self, attribute, value)

    @staticmethod
    def _checked_lengths(link_lengths: Sequence[float] | FloatArray, name: str) -> FloatArray:
        try:
            lengths = np.array(link_lengths, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidScenario(f"robot {name!r}.link_lengths: not numeric ({exc})") from None
        if lengths.ndim != 1 or lengths.size < 1:
            raise InvalidScenario(
                f"robot {name!r}.link_lengths: expected a non-empty list, got {link_lengths!r}")
        if lengths.size > MAX_DOF:
            raise InvalidScenario(
                f"robot {name!r}.link_lengths: {lengths.size} links exceed the limit of {MAX_DOF}")
        bad = np.flatnonzero(~(np.isfinite(lengths) & (lengths > 0.0)))
        if bad.size:
            k = int(bad[0])
            raise InvalidScenario(
                f"robot {name!r}.link_lengths[{k}]: must be finite and > 0 m, got {float(lengths[k])!r}")
        lengths.setflags(write=False)
        return lengths

    # -- kinematics -------------------------------------------------------------------------------

    def _joint_origins_and_ends(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``(p_0 .. p_{N-1}, p_1 .. p_N)``: joint origins and link ends, each (N, 2), m."""
        angles = np.cumsum(joint_positions(self, q))
        steps = np.asarray(self.link_lengths)[:, None] * np.stack(
            [np.cos(angles), np.sin(angles)], axis=1)
        ends = np.cumsum(steps, axis=0)
        origins = np.vstack([np.zeros((1, 2)), ends[:-1]])
        return origins, ends

    def point_positions(self, q: ArrayLike) -> dict[str, FloatArray]:
        """``{linkk: p_k, ee: p_N}``, each (2,), m."""
        _, ends = self._joint_origins_and_ends(q)
        positions = {name: ends[k].copy() for k, name in enumerate(self.link_names)}
        positions[EE_POINT] = ends[-1].copy()
        return positions

    def point_jacobians(self, q: ArrayLike,
                        points: Collection[str] | None = None) -> dict[str, FloatArray]:
        """``{linkk: J_k, ee: J_N}``, each (2 x N), m/rad (formula in the module docstring); all of
        them whatever ``points`` asks (they share one pass)."""
        origins, ends = self._joint_origins_and_ends(q)
        jacobians = {name: self._attached_jacobian(origins, ends[k], k)
                     for k, name in enumerate(self.link_names)}
        jacobians[EE_POINT] = jacobians[self.link_names[-1]].copy()
        return jacobians

    def ee_jacobian(self, q: ArrayLike) -> FloatArray:
        """``J_n`` (2 x N), m/rad: the linear-velocity Jacobian of the last link's end."""
        origins, ends = self._joint_origins_and_ends(q)
        return self._attached_jacobian(origins, ends[-1], self.dof - 1)

    def ee_pose(self, q: ArrayLike) -> FloatArray:
        """End-effector position ``p_N`` (2,), m (the planar task is position only)."""
        _, ends = self._joint_origins_and_ends(q)
        return ends[-1].copy()

    def segments(self, q: ArrayLike) -> list[tuple[str, FloatArray, FloatArray]]:
        """``[(linkk, p_{k-1}, p_k)]`` for k = 1 .. N, world frame, m."""
        origins, ends = self._joint_origins_and_ends(q)
        return [(name, origins[k].copy(), ends[k].copy()) for k, name in enumerate(self.link_names)]

    def segment_point_jacobian(self, q: ArrayLike, segment_name: str,
                               point: ArrayLike) -> FloatArray:
        """Jacobian (2 x N), m/rad, of world ``point`` fixed to link ``segment_name``.

        Column ``i`` is ``perp(point - p_{i-1})`` for joints ``i <= k`` that move link ``k``, zero after.
        """
        try:
            link_index = self.link_names.index(segment_name)
        except ValueError:
            raise InvalidProblem(
                f"segment_name: unknown segment {segment_name!r} of robot {self.name!r} "
                f"(known: {', '.join(self.link_names)})") from None
        origins, _ = self._joint_origins_and_ends(q)
        return self._attached_jacobian(origins, workspace_point(self, point), link_index)

    def _attached_jacobian(self, origins: FloatArray, point: FloatArray,
                           link_index: int) -> FloatArray:
        jacobian = np.zeros((2, self.dof))
        moving = link_index + 1
        jacobian[:, :moving] = _perp(point[None, :] - origins[:moving]).T
        return jacobian
