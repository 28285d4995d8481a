"""The robot interface every kinematic model offers, and the one place a :class:`Problem` is built.

``build_problem`` rejects a reference on ``ee_point`` (it is the constraint) and gives ``k_i = 1``
to a point missing from ``weights``; ``load_robot`` takes an optional ``base_dir`` for relative URDF
paths; the pose task's ``ee_pose`` is ``(p, log3(R))`` and its Jacobian rows are ``(v; omega)``
(below).

A robot here is kinematics only: joint positions ``q`` (rad) in, positions (m) and linear-velocity
Jacobians (m/rad) of named *control points* out. The paper's Eq. (2) ``Xd_i = J_i qd`` relates the
joint velocities ``qd`` (rad/s) to the velocity of control point ``i``; :func:`build_problem` turns
one reference velocity ``Xd_i`` per control point into one term ``k_i |Xd_i - J_i qd|^2`` of
cost (3), and the end-effector velocity into the constraint ``J_n qd = Xd_n`` of Eq. (7)/(11).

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

from collections.abc import Collection, Mapping
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray, as_vector, as_weight
from ..errors import InvalidProblem, InvalidScenario
from ..problem import Problem, Term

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


def build_problem(robot: Robot, q: ArrayLike, references: Mapping[str, ArrayLike],
                  weights: Mapping[str, float], ee_velocity: ArrayLike, *,
                  qdot_min: ArrayLike | None = None, qdot_max: ArrayLike | None = None,
                  ee_weight: float = 1.0, use_velocity_limits: bool = True) -> Problem:
    """The problem of cost (3) with constraint (7) for ``robot`` at joint positions ``q`` (rad).

    One :class:`~qpredund.problem.Term` ``k_i |Xd_i - J_i qd|^2`` per entry of ``references``
    (point name -> reference velocity ``Xd_i``, (workspace_dim,), m/s), in the mapping's order, with
    ``k_i = weights[point]`` (default 1.0 for a point missing from ``weights``; a weight for a known
    point without a reference is unused). The end-effector task is ``J_n qd = Xd_n`` with
    ``J_n = robot.ee_jacobian(q)`` and ``Xd_n = ee_velocity`` (ee_task_size,). The end-effector
    point itself cannot carry a reference: it is the constraint.

    Joint-velocity bounds (rad/s): explicit ``qdot_min``/``qdot_max`` win; a side left ``None`` is
    ``-robot.qdot_max``/``+robot.qdot_max`` when ``use_velocity_limits`` and unbounded otherwise.
    ``ee_weight`` is ``k_n`` of Eq. (12) (it never changes the constrained optimum).

    Raises:
        InvalidProblem: an unknown point name (in ``references`` or ``weights``), a reference on the
            end-effector point, a wrong-sized or non-finite ``q``, velocity or bound, a negative weight.
    """
    known = set(robot.control_points)
    for point in references:
        if is_ee_name(robot, point):
            raise InvalidProblem(
                f"references: {point!r} is the end-effector, whose velocity is the constraint "
                f"(give it as ee_velocity)")
    for mapping_name, mapping in (("references", references), ("weights", weights)):
        for point in mapping:
            if point not in known and not is_ee_name(robot, point):
                raise InvalidProblem(
                    f"{mapping_name}: unknown control point {point!r} of robot {robot.name!r} "
                    f"(known: {', '.join(robot.control_points)})")
    if robot.ee_point in references:
        raise InvalidProblem(
            f"references: {robot.ee_point!r} is the end-effector, whose velocity is the constraint "
            f"(give it as ee_velocity)")
    q_checked = joint_positions(robot, q)
    jacobians = robot.point_jacobians(q_checked, references.keys()) if references else {}
    lower = qdot_min
    upper = qdot_max
    if use_velocity_limits:
        lower = -robot.qdot_max if lower is None else lower
        upper = robot.qdot_max if upper is None else upper
    ee_jacobian = robot.ee_jacobian(q_checked)
    problem = _gathered_problem(jacobians, references, weights, ee_jacobian, ee_velocity,
                                lower, upper, ee_weight)
    if problem is not None:
        return problem
    # the long way, which names the first invalid field
    terms = tuple(
        Term(jacobian=jacobians[point], velocity=velocity,
             weight=as_weight(weights.get(point, 1.0), f"weights[{point!r}]"), point=point)
        for point, velocity in references.items())
    return Problem(terms=terms, ee_jacobian=ee_jacobian,
                   ee_velocity=ee_velocity, qdot_min=lower, qdot_max=upper, ee_weight=ee_weight)


def _gathered_problem(jacobians: Mapping[str, FloatArray], references: Mapping[str, ArrayLike],
                      weights: Mapping[str, float], ee_jacobian: FloatArray,
                      ee_velocity: ArrayLike, lower: ArrayLike | None, upper: ArrayLike | None,
                      ee_weight: float) -> Problem | None:
    """:func:`build_problem`'s problem from one array of every number
    (:meth:`Problem.from_buffer`), or ``None`` where a shape, type or value is not certified."""
    try:
        dof = ee_jacobian.shape[1]
        parts = [jacobians[point].ravel() for point in references]
        velocities = [np.asarray(v, dtype=np.float64) for v in references.values()]
        rows = [part.size // dof for part in parts]
        if any(v.shape != (r,) for v, r in zip(velocities, rows)):
            return None
        ee = np.asarray(ee_velocity, dtype=np.float64)
        buffer = np.concatenate([*parts, *velocities, ee_jacobian.ravel(), ee])
        qdot_min = None if lower is None else np.array(lower, dtype=np.float64)  # (copies: the
        qdot_max = None if upper is None else np.array(upper, dtype=np.float64)  # caller's stay)
        numbers = [float(weights.get(point, 1.0)) for point in references]
        ee_weight = float(ee_weight)
    except (TypeError, ValueError, KeyError, IndexError, AttributeError):
        return None
    if ee.shape != ee_jacobian.shape[:1]:
        return None
    return Problem.from_buffer(buffer, dof, rows, numbers, list(references), ee.size, qdot_min,
                               qdot_max, ee_weight)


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
