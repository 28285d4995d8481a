"""Spatial serial arm from a URDF, with Pinocchio kinematics (package ``pin``).

Control points are URDF frames (link or joint frames); the Jacobian ``J_i`` of the paper's Eq. (2)
is the linear-velocity rows of the frame Jacobian in ``pin.LOCAL_WORLD_ALIGNED`` (velocity of the
frame origin in world axes, m/rad). The end-effector task is either its position (3 rows, m/s) or
its pose (6 rows: linear velocity in m/s over angular velocity in rad/s, both world axes);
``ee_pose`` returns the position, or for a pose task ``(p, log3(R))`` with ``R`` the frame's world
rotation.

Segments (for collision distances) run along the kinematic chain from the world origin to the
end-effector frame: from each joint origin on that chain to the next, and from the last joint to the
end-effector frame. A segment is rigidly attached to the body of the joint it starts at and is named
after the URDF link the next joint is mounted on, which is the link it lies in (``panda_link4`` runs
from joint 4 to joint 5; a UR5's ``forearm_link`` from ``elbow_joint`` to ``wrist_1_joint``, as the
forearm does; its fixed first segment is ``base_link``, the link ``shoulder_pan_joint`` sits on, not
the URDF's root ``world``, the name it had before and still accepted as an alias); the last one,
to the end-effector frame, after the last joint's link. Zero-length ones (coincident joint origins)
are left out. The Jacobian of a world point ``x`` attached to joint ``j``'s body is

    J_x = J_v,j - [x - o_j]_x J_w,j                                                   [m/rad]

with ``(J_v,j; J_w,j)`` joint ``j``'s Jacobian in ``LOCAL_WORLD_ALIGNED`` and ``o_j`` its origin.

Everything structural (model, data, frame ids, segment table) is built once in ``__init__``. A call
at a new ``q`` runs ``computeJointJacobians`` (which includes the forward kinematics) and
``updateFramePlacements`` once; further calls at the same ``q`` reuse them. A lock makes the shared
Pinocchio ``Data`` safe to use from several threads.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import InvalidProblem, InvalidScenario
from ..problem import FloatArray
from .base import EE_POINT, joint_limits, joint_positions, workspace_point

#: End-effector task kinds and their number of rows. ``axis-x|y|z``: the position plus the direction
#: of that tool-frame axis (5 rows, the roll about the axis left free; see ``ee_jacobian``).
EE_TASK_ROWS = {"position": 3, "pose": 6, "axis-x": 5, "axis-y": 5, "axis-z": 5}
#: A URDF limit beyond this magnitude (Pinocchio's "no limit" sentinel) is treated as infinite.
UNLIMITED = 1e30
#: A segment shorter than this (m) joins coincident joint origins and is left out.
MIN_SEGMENT_LENGTH = 1e-9


@dataclass(frozen=True)
class _Segment:
    """A link segment: from joint ``start_joint``'s origin to ``end_joint``'s origin or a frame's."""

    name: str
    start_joint: int
    end_joint: int | None
    end_frame: int | None


def _skew(vector: FloatArray) -> FloatArray:
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


class PinocchioArm:
    """Serial arm read from a URDF; see the module docstring for the kinematics.

    Args:
        urdf_path: the URDF file (kinematics only; meshes are not loaded).
        ee_frame: the end-effector frame's name (a link of the URDF).
        control_frames: frames that become control points, in order; ``"ee"`` is added as the alias
            of ``ee_frame``.
        ee_task: ``"position"`` (3 rows) or ``"pose"`` (6 rows).
        name: the robot's name; default the URDF's robot name.

    Joint limits ``q_min``, ``q_max`` (rad) and ``qdot_max`` (rad/s) are the URDF's.

    Raises:
        InvalidScenario: unreadable URDF, a joint that is not a 1-DoF revolute/prismatic joint, an
            unknown frame, an unknown ``ee_task``, missing or inconsistent limits.
    """

    def __init__(self, urdf_path: str | Path, ee_frame: str, control_frames: Sequence[str] = (),
                 ee_task: str = "position", name: str | None = None) -> None:
        model = self._load_model(Path(urdf_path))
        self.name: str = str(model.name if name is None else name)
        self._model = model
        self._data = model.createData()
        self.dof: int = int(model.nv)
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        if ee_task not in EE_TASK_ROWS:
            raise InvalidScenario(
                f"robot {self.name!r}.ee_task: unknown task {ee_task!r} "
                f"(known: {', '.join(EE_TASK_ROWS)})")
        self.ee_task: str = ee_task
        self.ee_task_size: int = EE_TASK_ROWS[ee_task]
        self.workspace_dim: int = 3
        self.ee_point: str = EE_POINT
        self.ee_frame: str = ee_frame
        self._ee_frame_id = self._frame_id(ee_frame, "ee_frame")
        control_frames = tuple(str(frame) for frame in control_frames)
        if EE_POINT in control_frames:
            raise InvalidScenario(
                f"robot {self.name!r}.control_frames: {EE_POINT!r} is reserved for the end-effector")
        self._control_frame_ids = tuple(
            (frame, self._frame_id(frame, f"control_frames[{index}]"))
            for index, frame in enumerate(control_frames))
        self.control_points: tuple[str, ...] = control_frames + (EE_POINT,)
        self.q_min, self.q_max, self.qdot_max = self._limits(model)
        self._segments = self._segment_table(model)
        self._segment_by_name = {segment.name: segment for segment in self._segments}
        for segment in self._segments:  # the earlier names (the start body's first link)
            self._segment_by_name.setdefault(self._body_name(model, segment.start_joint), segment)
        self._lock = threading.Lock()
        self._q_loaded = np.full(self.dof, np.nan)

    # -- construction -----------------------------------------------------------------------------

    @staticmethod
    def _load_model(path: Path) -> pin.Model:
        if not path.is_file():
            raise InvalidScenario(f"urdf path: no such file {str(path)!r}")
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            raise InvalidScenario(f"urdf path {str(path)!r}: cannot be parsed ({exc})") from None
        if model.nv < 1:
            raise InvalidScenario(f"urdf path {str(path)!r}: the model has no moving joint")
        for joint_id in range(1, model.njoints):
            joint = model.joints[joint_id]
            if joint.nq != 1 or joint.nv != 1:
                raise InvalidScenario(
                    f"urdf path {str(path)!r}: joint {model.names[joint_id]!r} of type "
                    f"{joint.shortname()} is not a 1-DoF revolute or prismatic joint")
        return model

    def _frame_id(self, frame: str, field_name: str) -> int:
        if not self._model.existFrame(frame):
            known = ", ".join(sorted({f.name for f in self._model.frames if f.name != "universe"}))
            raise InvalidScenario(
                f"robot {self.name!r}.{field_name}: unknown frame {frame!r} (known: {known})")
        return int(self._model.getFrameId(frame))

    def _limits(self, model: pin.Model) -> tuple[FloatArray, FloatArray, FloatArray]:
        lower = np.array(model.lowerPositionLimit, dtype=np.float64)
        upper = np.array(model.upperPositionLimit, dtype=np.float64)
        lower[lower <= -UNLIMITED] = -np.inf
        upper[upper >= UNLIMITED] = np.inf
        speed = np.array(model.velocityLimit, dtype=np.float64)
        return joint_limits(lower, upper, speed, dof=self.dof, owner=f"robot {self.name!r}")

    def _body_name(self, model: pin.Model, joint_id: int) -> str:
        for frame in model.frames:
            if frame.parentJoint == joint_id and frame.type == pin.FrameType.BODY:
                return str(frame.name)
        return str(model.names[joint_id])

    def _mount_link(self, model: pin.Model, joint_id: int) -> str:
        """The URDF link joint ``joint_id`` is mounted on (its parent link)."""
        frame = model.frames[model.getFrameId(model.names[joint_id], pin.FrameType.JOINT)]
        while frame.type != pin.FrameType.BODY and frame.parentFrame < len(model.frames):
            parent = model.frames[frame.parentFrame]
            if parent is frame or parent.name == frame.name:
                break
            frame = parent
        return str(frame.name) if frame.type == pin.FrameType.BODY else self._body_name(
            model, int(model.parents[joint_id]))

    def _segment_table(self, model: pin.Model) -> tuple[_Segment, ...]:
        ee_joint = int(model.frames[self._ee_frame_id].parentJoint)
        chain = [int(j) for j in model.supports[ee_joint]]  # universe (0) ... ee_joint
        segments = []
        for start, end in zip(chain[:-1], chain[1:]):
            if np.linalg.norm(model.jointPlacements[end].translation) > MIN_SEGMENT_LENGTH:
                segments.append(_Segment(self._mount_link(model, end), start, end, None))
        if np.linalg.norm(model.frames[self._ee_frame_id].placement.translation) > MIN_SEGMENT_LENGTH:
            segments.append(_Segment(self._body_name(model, ee_joint), ee_joint, None,
                                     self._ee_frame_id))
        return tuple(segments)

    @property
    def segment_names(self) -> tuple[str, ...]:
        """Names of the link segments, base to end-effector."""
        return tuple(segment.name for segment in self._segments)

    # -- kinematics -------------------------------------------------------------------------------

    def _load(self, q: ArrayLike) -> FloatArray:
        """Validate ``q`` and bring the Pinocchio data up to date with it (caller holds the lock)."""
        q_checked = joint_positions(self, q)
        if not np.array_equal(q_checked, self._q_loaded):
            pin.computeJointJacobians(self._model, self._data, q_checked)
            pin.updateFramePlacements(self._model, self._data)
            self._q_loaded[:] = q_checked
        return q_checked

    def point_positions(self, q: ArrayLike) -> dict[str, FloatArray]:
        """World position (3,), m, of every control frame and of ``ee``."""
        with self._lock:
            self._load(q)
            frames = self._data.oMf
            positions = {point: np.array(frames[fid].translation)
                         for point, fid in self._control_frame_ids}
            positions[EE_POINT] = np.array(frames[self._ee_frame_id].translation)
        return positions

    def point_jacobians(self, q: ArrayLike) -> dict[str, FloatArray]:
        """Linear-velocity Jacobian (3 x dof), m/rad, of every control frame and of ``ee``."""
        with self._lock:
            self._load(q)
            jacobians = {point: self._frame_jacobian(fid, 3)
                         for point, fid in self._control_frame_ids}
            jacobians[EE_POINT] = self._frame_jacobian(self._ee_frame_id, 3)
        return jacobians

    def ee_jacobian(self, q: ArrayLike) -> FloatArray:
        """``J_n``: 3 x dof (position task, m/rad), 6 x dof (pose task, rows (v; omega)) or 5 x dof
        (tool-axis task ``axis-k``: ``v`` over ``e_i' omega`` for the two tool-frame axes ``e_i``
        other than ``e_k``, in world coordinates: the turn rates that tilt axis ``k``; the roll
        about it is free)."""
        with self._lock:
            self._load(q)
            if not self.ee_task.startswith("axis-"):
                return self._frame_jacobian(self._ee_frame_id, self.ee_task_size)
            jacobian = self._frame_jacobian(self._ee_frame_id, 6)
            rotation = self._data.oMf[self._ee_frame_id].rotation
            tilt = rotation[:, self._tilt_axes].T @ jacobian[3:]
            return np.ascontiguousarray(np.vstack([jacobian[:3], tilt]))

    @property
    def _tilt_axes(self) -> list[int]:
        axis = "xyz".index(self.ee_task[-1])
        return [i for i in range(3) if i != axis]

    def axis_task_velocity(self, q: ArrayLike, velocity: ArrayLike, axis_desired: ArrayLike,
                           gain: float) -> FloatArray:
        """``Xd_n`` (5,) of a tool-axis task: the linear ``velocity`` (m/s) and the tilt rates
        ``e_i' omega`` (rad/s) of ``omega = gain (a x a_d)``, which turns the tool axis ``a``
        towards the unit direction ``axis_desired`` (``gain`` 1/s)."""
        if not self.ee_task.startswith("axis-"):
            raise InvalidProblem(f"ee_task: {self.ee_task!r} is not a tool-axis task")
        target = workspace_point(self, axis_desired, "axis_desired")
        length = float(np.linalg.norm(target))
        if not length > 0.0:
            raise InvalidProblem("axis_desired: zero vector (a direction is needed)")
        linear = workspace_point(self, velocity, "velocity")
        with self._lock:
            self._load(q)
            rotation = np.array(self._data.oMf[self._ee_frame_id].rotation)
        axis = rotation[:, "xyz".index(self.ee_task[-1])]
        omega = float(gain) * np.cross(axis, target / length)
        return np.concatenate([linear, rotation[:, self._tilt_axes].T @ omega])

    def ee_pose(self, q: ArrayLike) -> FloatArray:
        """Position (3,), m; for a pose task ``(p, log3(R))`` (6,), m and rad; for a tool-axis task
        ``(p, a)`` (6,), ``a`` the unit tool axis; world frame."""
        with self._lock:
            self._load(q)
            placement = self._data.oMf[self._ee_frame_id]
            if self.ee_task == "position":
                return np.array(placement.translation)
            if self.ee_task.startswith("axis-"):
                axis = placement.rotation[:, "xyz".index(self.ee_task[-1])]
                return np.concatenate([placement.translation, axis])
            return np.concatenate([placement.translation, pin.log3(placement.rotation)])

    def segments(self, q: ArrayLike) -> list[tuple[str, FloatArray, FloatArray]]:
        """Link segments ``(name, start, end)``, world frame, m (see the module docstring)."""
        with self._lock:
            self._load(q)
            joints = self._data.oMi
            frames = self._data.oMf
            return [(segment.name, np.array(joints[segment.start_joint].translation),
                     np.array(joints[segment.end_joint].translation if segment.end_frame is None
                              else frames[segment.end_frame].translation))
                    for segment in self._segments]

    def segment_point_jacobian(self, q: ArrayLike, segment_name: str,
                               point: ArrayLike) -> FloatArray:
        """Jacobian (3 x dof), m/rad, of world ``point`` fixed to the body carrying ``segment_name``."""
        segment = self._segment_by_name.get(segment_name)
        if segment is None:
            raise InvalidProblem(
                f"segment_name: unknown segment {segment_name!r} of robot {self.name!r} "
                f"(known: {', '.join(self.segment_names)})")
        x = workspace_point(self, point)
        if segment.start_joint == 0:
            joint_positions(self, q)
            return np.zeros((3, self.dof))
        with self._lock:
            self._load(q)
            jacobian = pin.getJointJacobian(self._model, self._data, segment.start_joint,
                                            pin.LOCAL_WORLD_ALIGNED)
            offset = x - self._data.oMi[segment.start_joint].translation
        return jacobian[:3] - _skew(offset) @ jacobian[3:]

    def _frame_jacobian(self, frame_id: int, rows: int) -> FloatArray:
        """First ``rows`` rows of the frame's ``LOCAL_WORLD_ALIGNED`` Jacobian (v; omega), C order."""
        jacobian = pin.getFrameJacobian(self._model, self._data, frame_id, pin.LOCAL_WORLD_ALIGNED)
        return np.ascontiguousarray(jacobian[:rows])


#: The bundled kinematic model of the Franka Emika Panda (see the comment in the file).
PANDA_URDF = Path(__file__).resolve().parent / "data" / "panda.urdf"
#: The Panda's end-effector: the hand's tool centre point, 0.2104 m beyond the wrist flange axis.
PANDA_EE_FRAME = "panda_hand_tcp"
#: The Panda's default control points: the link origins that move (shoulder ``panda_link3``, elbow
#: ``panda_link4``, forearm ``panda_link5``, wrist ``panda_link7``) and the flange ``panda_link8``.
#: ``panda_link1``/``panda_link2`` sit on joint 1's axis at a fixed height (zero Jacobian) and
#: ``panda_link6`` coincides with ``panda_link5``, so they are left out.
PANDA_CONTROL_FRAMES = ("panda_link3", "panda_link4", "panda_link5", "panda_link7", "panda_link8")


def panda_arm(ee_task: str = "position", control_frames: Sequence[str] = PANDA_CONTROL_FRAMES,
              ee_frame: str = PANDA_EE_FRAME, name: str = "panda") -> PinocchioArm:
    """The bundled 7-DoF Franka Panda (position task by default: 4 redundant DoF; pose: 1)."""
    return PinocchioArm(PANDA_URDF, ee_frame=ee_frame, control_frames=control_frames,
                        ee_task=ee_task, name=name)
