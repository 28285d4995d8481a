"""The robot interface every kinematic model offers.

``load_robot`` takes an optional ``base_dir`` for relative URDF paths; the pose task's
``ee_pose`` is ``(p, log3(R))`` and its Jacobian rows are ``(v; omega)`` (below).

A robot here is kinematics only: joint positions ``q`` (rad) in, positions (m) and linear-velocity
Jacobians (m/rad) of named *control points* out. The paper's Eq. (2) ``Xd_i = J_i qd`` relates the
joint velocities ``qd`` (rad/s) to the velocity of control point ``i``; the terms of
:mod:`qpredund.terms` turn one reference velocity ``Xd_i`` per control point into one term ``k_i
|Xd_i - J_i qd|^2`` of cost (3), and the end-effector velocity into the constraint ``J_n qd =
Xd_n`` of Eq. (7)/(11) (:func:`qpredund.step.build_step`).

Conventions shared by every implementation:

* ``control_points`` names every point with a Jacobian, including ``ee_point`` (``"ee"``), which is
  an alias of the end-effector point (for :class:`~qpredund.robots.planar.PlanarArm` it coincides
  with the last link's end, ``linkN``).
* ``point_positions``/``point_jacobians`` are in the world frame, ``workspace_dim`` rows
  (2 planar, 3 spatial); the Jacobian of a point is its *linear* velocity Jacobian.
* ``ee_task_size`` is 2 (planar position), 3 (spatial position), 5 (position and the direction of
  one tool axis, :class:`~qpredund.robots.PinocchioArm`'s ``axis-x|y|z``) or 6 (spatial pose). For a pose task
  ``ee_jacobian`` stacks the linear velocity of the end-effector point over the angular velocity of
  its frame, both in world axes (Pinocchio's ``LOCAL_WORLD_ALIGNED``), so the task velocity
  ``Xd_n = (v, omega)`` is in m/s and rad/s; ``ee_pose`` then returns ``(p, r)`` with ``r`` the
  rotation vector (``log3`` of the world rotation, rad). For position tasks ``ee_pose`` is the
  position. Note that ``omega`` is not the time derivative of ``r``: an orientation error must be
  turned into an angular velocity (e.g. ``log3(R_d R^T)`` in world axes) by the caller.
* ``segments`` lists the rigid link segments ``(name, start, end)`` in the world frame that collision
  distances are measured to; ``segment_point_jacobian`` gives the linear-velocity Jacobian of any
  world point rigidly attached to the body that carries a segment.

Joint positions are validated at this edge: a wrong-sized or non-finite ``q`` raises
:class:`~qpredund.errors.InvalidProblem` naming ``q``; an unknown segment or point name raises it
naming the name. Robot *descriptions* (URDF files, ``load_robot`` specs) raise
:class:`~qpredund.errors.InvalidScenario`.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray, as_vector
from ..errors import InvalidScenario

#: The name every robot gives its end-effector control point.
EE_POINT = "ee"


@runtime_checkable
class Robot(Protocol):
    """Kinematic model of a serial arm, as used by the controller, the simulation and the service.

    Attributes:
        name: the robot's name (the service's model key).
        dof: number of joints ``n`` (columns of every Jacobian).
        joint_names: one name per joint, in ``q`` order.
        q_min, q_max: joint position limits (dof,), rad.
        qdot_max: symmetric joint-velocity limit (dof,), rad/s: ``|qd_j| <= qdot_max_j``.
        control_points: every named point with a Jacobian, including ``ee_point``.
        ee_point: ``"ee"``.
        ee_task_size: rows of the end-effector task (2 planar, 3 position, 5 tool axis, 6 pose).
        workspace_dim: 2 (planar) or 3 (spatial): rows of point positions and point Jacobians.
    """

    # read-only (properties), so that frozen dataclasses and plain attributes both conform
    @property
    def name(self) -> str: ...
    @property
    def dof(self) -> int: ...
    @property
    def joint_names(self) -> tuple[str, ...]: ...
    @property
    def q_min(self) -> FloatArray: ...
    @property
    def q_max(self) -> FloatArray: ...
    @property
    def qdot_max(self) -> FloatArray: ...
    @property
    def control_points(self) -> tuple[str, ...]: ...
    @property
    def ee_point(self) -> str: ...
    @property
    def ee_task_size(self) -> int: ...
    @property
    def workspace_dim(self) -> int: ...

    def point_positions(self, q: ArrayLike) -> dict[str, FloatArray]:
        """World position (workspace_dim,), m, of every control point at ``q`` (rad)."""
        ...

    def point_jacobians(self, q: ArrayLike,
                        points: Collection[str] | None = None) -> dict[str, FloatArray]:
        """Linear-velocity Jacobian ``J_i`` (workspace_dim x dof), m/rad, of every control point
        (``points``: at least those; a robot may compute the others too)."""
        ...

    def ee_jacobian(self, q: ArrayLike) -> FloatArray:
        """End-effector task Jacobian ``J_n`` (ee_task_size x dof) of Eq. (1)/(7)."""
        ...

    def ee_pose(self, q: ArrayLike) -> FloatArray:
        """End-effector position (workspace_dim,), m; for a pose task ``(p, log3(R))`` (6,)."""
        ...

    def segments(self, q: ArrayLike) -> list[tuple[str, FloatArray, FloatArray]]:
        """Rigid link segments ``(name, start, end)`` in the world frame, m."""
        ...

    def segment_point_jacobian(self, q: ArrayLike, segment_name: str,
                               point: ArrayLike) -> FloatArray:
        """Linear-velocity Jacobian (workspace_dim x dof) of world ``point`` fixed to the segment's body."""
        ...


def is_ee_name(robot: Robot, name: str) -> bool:
    """``name`` is the end-effector: ``robot.ee_point`` (``"ee"``) or its frame name (``ee_frame``,
    e.g. ``tool0``, for robots that have one), accepted wherever a point name is."""
    return name == robot.ee_point or (bool(name) and name == getattr(robot, "ee_frame", None))


def joint_positions(robot: Robot, q: ArrayLike) -> FloatArray:
    """Validate ``q`` as a finite (dof,) vector of joint positions, rad (raises InvalidProblem)."""
    return as_vector(q, "q", size=robot.dof)


def workspace_point(robot: Robot, point: ArrayLike, field_name: str = "point") -> FloatArray:
    """Validate a finite (workspace_dim,) world point, m (raises InvalidProblem)."""
    return as_vector(point, field_name, size=robot.workspace_dim)


def joint_limits(q_min: ArrayLike, q_max: ArrayLike, qdot_max: ArrayLike, dof: int,
                 owner: str) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Validate robot limits: ``q_min < q_max`` (rad, may be infinite), ``0 < qdot_max < inf`` (rad/s).

    Raises:
        InvalidScenario: naming ``owner`` (the robot), the field, the joint index and the value.
    """
    arrays = []
    for field_name, value in (("q_min", q_min), ("q_max", q_max), ("qdot_max", qdot_max)):
        try:
            array = np.array(value, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise InvalidScenario(f"{owner}.{field_name}: not a numeric vector ({exc})") from None
        if array.size != dof:
            raise InvalidScenario(
                f"{owner}.{field_name}: has {array.size} values, expected {dof} (one per joint)")
        if np.isnan(array).any():
            index = int(np.flatnonzero(np.isnan(array))[0])
            raise InvalidScenario(f"{owner}.{field_name}[{index}]: NaN")
        array.setflags(write=False)
        arrays.append(array)
    lower, upper, speed = arrays
    crossed = np.flatnonzero(~(lower < upper))
    if crossed.size:
        j = int(crossed[0])
        raise InvalidScenario(
            f"{owner}: q_min[{j}] = {float(lower[j])!r} is not below q_max[{j}] = {float(upper[j])!r}")
    bad_speed = np.flatnonzero(~((speed > 0.0) & np.isfinite(speed)))
    if bad_speed.size:
        j = int(bad_speed[0])
        raise InvalidScenario(
            f"{owner}.qdot_max[{j}]: must be finite and > 0 rad/s, got {float(speed[j])!r}")
    return lower, upper, speed


def continuous_joints(robot: Robot) -> tuple[bool, ...]:
    """Per joint: whether it is continuous (a robot without the attribute has none)."""
    return tuple(getattr(robot, "continuous_joints", (False,) * robot.dof))


def locked_joints(robot: Robot) -> dict[str, float]:
    """Joints removed from the robot's model, name -> position (m or rad); empty for most robots."""
    return dict(getattr(robot, "locked_joints", {}))


def segment_names(robot: Robot) -> tuple[str, ...]:
    """Names of the robot's link segments (what per-link radii are keyed by), base to end-effector."""
    q = np.clip(np.zeros(robot.dof), robot.q_min, robot.q_max)
    return tuple(name for name, _, _ in robot.segments(q))
