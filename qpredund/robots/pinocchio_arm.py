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

With a collision geometry (``collision_model``), a zero-length segment is kept when its body carries
geometry; ``collision_mode = "exact"`` measures clearances from that geometry with coal
(:mod:`.collision_bodies`), ``"capsules"`` replaces each such segment by the axis of a capsule fitted
to the body's shapes and sets ``link_radii`` to the fitted radii.

Everything structural (model, data, frame ids, segment table) is built once in ``__init__``. A call
at a new ``q`` runs ``computeJointJacobians`` (which includes the forward kinematics) and
``updateFramePlacements`` once; further calls at the same ``q`` reuse them. A lock makes the shared
Pinocchio ``Data`` safe to use from several threads.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..arrays import FloatArray
from ..errors import InvalidProblem, InvalidScenario
from ..geometry.distance import Clearance
from ..geometry.obstacles import Obstacle
from .base import EE_POINT, joint_limits, joint_positions, workspace_point
from .collision_bodies import CollisionBodies
from .model_build import (
    FrameSpec,
    add_frames,
    check_joints,
    configuration,
    frame_id,
    lock_joints,
    merge_frames,
)

#: End-effector task kinds and their number of rows. ``axis-x|y|z``: the position plus the direction
#: of that tool-frame axis (5 rows, the roll about the axis left free; see ``ee_jacobian``).
EE_TASK_ROWS = {"position": 3, "pose": 6, "axis-x": 5, "axis-y": 5, "axis-z": 5}
#: A URDF limit beyond this magnitude (Pinocchio's "no limit" sentinel) is treated as infinite.
UNLIMITED = 1e30
#: How a loaded collision geometry is used: exact distances (coal) or capsules fitted to it.
COLLISION_MODES = ("exact", "capsules")
#: A segment shorter than this (m) joins coincident joint origins and is left out.
MIN_SEGMENT_LENGTH = 1e-9


@dataclass(frozen=True)
class _Segment:
    """A link segment: from joint ``start_joint``'s origin to ``end_joint``'s origin or a frame's."""

    name: str
    start_joint: int
    end_joint: int | None
    end_frame: int | None
    local: tuple[FloatArray, FloatArray] | None = None   # fitted capsule axis, joint frame, m


def _skew(vector: FloatArray) -> FloatArray:
    x, y, z = vector
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


class PinocchioArm:
    """Serial arm from a URDF or a Pinocchio model; see the module docstring for the kinematics.

    Args:
        source: the URDF file (kinematics only; meshes are not loaded) or a ``pin.Model``.
        ee_frame: the end-effector frame's name (a link of the URDF or an added frame).
        control_frames: frames that become control points, in order; ``"ee"`` is added as the alias
            of ``ee_frame``.
        ee_task: ``"position"`` (3 rows) or ``"pose"`` (6 rows).
        name: the robot's name; default the model's name.
        frames: frames to add to the model (:class:`~qpredund.robots.model_build.FrameSpec`).
        locked_joints: joint name -> fixed position (m or rad): those joints are removed.
        collision_model, collision_mode: the URDF's collision geometry and how it is used
            (``"exact"``: coal clearances; ``"capsules"``: capsules fitted to it).
        disabled_link_pairs: link pairs never checked for self-collision (an SRDF's).
        link_radii: segment name -> capsule radius (m): the robot's own radii (``link_radii``,
            over fitted ones), used unless a request's or scenario's ``link_radii`` names the link.

    ``q`` holds one value per velocity DoF: the angle (rad) of a continuous joint, mapped to
    Pinocchio's ``(cos, sin)`` inside. ``continuous_joints`` flags those joints; their position
    limits are infinite. Other limits ``q_min``, ``q_max`` (rad) and ``qdot_max`` (rad/s) are the
    URDF's; ``joint_names`` lists the active (not locked) joints.

    Raises:
        InvalidScenario: unreadable URDF, a joint that is not 1-DoF revolute, prismatic or
            continuous, an unknown frame, an unknown ``ee_task``, missing or inconsistent limits, a
            bad added frame or locked joint.
    """

    def __init__(self, source: str | Path | pin.Model, ee_frame: str,
                 control_frames: Sequence[str] = (), ee_task: str = "position",
                 name: str | None = None, *, frames: Sequence[FrameSpec] = (),
                 locked_joints: Mapping[str, float] | None = None,
                 collision_model: pin.GeometryModel | None = None,
                 collision_mode: str = "exact",
                 disabled_link_pairs: Sequence[tuple[str, str]] = (),
                 link_radii: Mapping[str, float] | None = None) -> None:
        model = source if isinstance(source, pin.Model) else self._load_model(Path(source))
        self.name: str = str(model.name if name is None else name)
        owner = f"robot {self.name!r}"
        check_joints(model, owner)
        model, collision_model = lock_joints(add_frames(model, frames, owner),
                                             dict(locked_joints or {}), owner, collision_model)
        self.continuous_joints: tuple[bool, ...] = check_joints(model, owner)
        self.locked_joints: dict[str, float] = {
            key: float(value) for key, value in (locked_joints or {}).items()}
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
        carriers = (frozenset() if collision_model is None
                    else frozenset(int(g.parentJoint) for g in collision_model.geometryObjects))
        self._segments = self._segment_table(model, carriers)
        self._segment_by_name = self._segment_index(model)
        if collision_mode not in COLLISION_MODES:
            raise InvalidScenario(f"{owner}.collision_geometry: unknown mode {collision_mode!r} "
                                  f"(known: {', '.join(COLLISION_MODES)})")
        bodies = None if collision_model is None else CollisionBodies(
            collision_model, [(s.name, s.start_joint) for s in self._segments], owner)
        #: Per-segment capsule radii fitted to the collision geometry ("capsules" mode), m: the
        #: default radius of those links (an explicit link_radii entry still wins).
        self.link_radii: dict[str, float] = {}
        if bodies is not None and collision_mode == "capsules":
            fitted = bodies.fitted_capsules()
            self._segments = tuple(
                replace(s, local=fitted[s.name][:2]) if s.name in fitted else s
                for s in self._segments)
            self._segment_by_name = self._segment_index(model)
            self.link_radii = {name: radius for name, (_, _, radius) in fitted.items()}
        self.link_radii.update(self._checked_radii(link_radii or {}))
        self._collision = bodies if collision_mode == "exact" else None
        self.disabled_collision_pairs: tuple[tuple[str, str], ...] = self._disabled_segment_pairs(
            model, disabled_link_pairs)
        self._lock = threading.Lock()
        self._q_loaded = np.full(self.dof, np.nan)
        self._has_continuous = any(self.continuous_joints)

    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (frames added, joints locked); its ``nq`` exceeds ``dof`` by one
        per continuous joint."""
        return self._model

    def configuration(self, q: ArrayLike) -> FloatArray:
        """Pinocchio's configuration vector (model.nq,) of joint positions ``q`` (dof,), rad or m."""
        q_checked = joint_positions(self, q)
        return configuration(self._model, q_checked) if self._has_continuous else q_checked

    # -- construction -----------------------------------------------------------------------------

    @staticmethod
    def _load_model(path: Path) -> pin.Model:
        if not path.is_file():
            raise InvalidScenario(f"urdf path: no such file {str(path)!r}")
        try:
            return pin.buildModelFromUrdf(str(path))
        except (RuntimeError, ValueError) as exc:
            raise InvalidScenario(f"urdf path {str(path)!r}: cannot be parsed ({exc})") from None

    def _frame_id(self, frame: str, field_name: str) -> int:
        return frame_id(self._model, frame, f"robot {self.name!r}.{field_name}")

    def _limits(self, model: pin.Model) -> tuple[FloatArray, FloatArray, FloatArray]:
        index_q = [int(model.joints[j].idx_q) for j in range(1, model.njoints)]
        lower = np.array(model.lowerPositionLimit, dtype=np.float64)[index_q]
        upper = np.array(model.upperPositionLimit, dtype=np.float64)[index_q]
        continuous = np.array(self.continuous_joints, dtype=bool)
        lower[(lower <= -UNLIMITED) | continuous] = -np.inf
        upper[(upper >= UNLIMITED) | continuous] = np.inf
        speed = np.array(model.velocityLimit, dtype=np.float64)
        for j in np.flatnonzero(~((speed > 0.0) & (speed < UNLIMITED))):
            raise InvalidScenario(
                f"robot {self.name!r}: joint {self.joint_names[j]!r} has no velocity limit "
                f"(got {float(speed[j])!r} rad/s; give <limit velocity=...> in the URDF)")
        return joint_limits(lower, upper, speed, dof=self.dof, owner=f"robot {self.name!r}")

    def _checked_radii(self, radii: Mapping[str, float]) -> dict[str, float]:
        names = [segment.name for segment in self._segments]
        checked = {}
        for link, radius in radii.items():
            where = f"robot {self.name!r}.link_radii.{link}"
            if link not in self._segment_by_name:  # a segment name or an earlier alias of one
                raise InvalidScenario(f"{where}: not a link segment (segments: {', '.join(names)})")
            if (isinstance(radius, bool) or not isinstance(radius, (int, float))
                    or not np.isfinite(radius) or radius < 0.0):
                raise InvalidScenario(f"{where}: must be a finite number >= 0 m, got {radius!r}")
            checked[self._segment_by_name[link].name] = float(radius)
        return checked

    def _disabled_segment_pairs(self, model: pin.Model, link_pairs: Sequence[tuple[str, str]]
                                ) -> tuple[tuple[str, str], ...]:
        """Segment pairs every link pair of which is disabled (an SRDF's ``disable_collisions``).

        A segment's links are the bodies fixed to the joint it starts at (after locking, a locked
        finger is one of the hand's links), so two segments are skipped for self-collision only
        when no pair of their links may collide.
        """
        disabled = {frozenset(pair) for pair in link_pairs}
        if not disabled:
            return ()
        links = {segment.name: [str(f.name) for f in model.frames
                                if f.type == pin.FrameType.BODY
                                and int(f.parentJoint) == segment.start_joint]
                 for segment in self._segments}
        names = [segment.name for segment in self._segments]
        return tuple((a, b) for i, a in enumerate(names) for b in names[i + 1:]
                     if links[a] and links[b]
                     and all(frozenset((la, lb)) in disabled for la in links[a] for lb in links[b]))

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

    def _segment_index(self, model: pin.Model) -> dict[str, _Segment]:
        """Segment name -> segment, with the earlier names (the start body's first link, e.g. a
        URDF's root ``world``) as aliases."""
        index = {segment.name: segment for segment in self._segments}
        for segment in self._segments:
            index.setdefault(self._body_name(model, segment.start_joint), segment)
        return index

    def _segment_table(self, model: pin.Model, carriers: frozenset[int]) -> tuple[_Segment, ...]:
        """Segments along the chain; a zero-length one is kept when its body carries collision
        geometry (joint ids in ``carriers``), so that the geometry has a segment."""
        ee_joint = int(model.frames[self._ee_frame_id].parentJoint)
        chain = [int(j) for j in model.supports[ee_joint]]  # universe (0) ... ee_joint
        segments = []
        for start, end in itertools.pairwise(chain):
            if (np.linalg.norm(model.jointPlacements[end].translation) > MIN_SEGMENT_LENGTH
                    or start in carriers):
                segments.append(_Segment(self._mount_link(model, end), start, end, None))
        if (np.linalg.norm(model.frames[self._ee_frame_id].placement.translation) > MIN_SEGMENT_LENGTH
                or ee_joint in carriers):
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
            pin.computeJointJacobians(self._model, self._data, self.configuration(q_checked))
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

    def point_jacobians(self, q: ArrayLike,
                        points: Collection[str] | None = None) -> dict[str, FloatArray]:
        """Linear-velocity Jacobian (3 x dof), m/rad, of every control frame and of ``ee``
        (``points``: of those only)."""
        with self._lock:
            self._load(q)
            jacobians = {point: self._frame_jacobian(fid, 3)
                         for point, fid in self._control_frame_ids
                         if points is None or point in points}
            if points is None or EE_POINT in points:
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
            return [(segment.name, *self._segment_ends(segment, joints, frames))
                    for segment in self._segments]

    @staticmethod
    def _segment_ends(segment: _Segment, joints: Any, frames: Any  # data.oMi, data.oMf (pin.SE3)
                      ) -> tuple[FloatArray, FloatArray]:
        """World ends of a segment: its joint origins (or frame), or its fitted capsule axis."""
        if segment.local is not None:
            placement = joints[segment.start_joint]
            return placement.act(segment.local[0]), placement.act(segment.local[1])
        return (np.array(joints[segment.start_joint].translation),
                np.array(joints[segment.end_joint].translation if segment.end_frame is None
                         else frames[segment.end_frame].translation))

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
            jacobian = np.reshape(pin.getJointJacobian(self._model, self._data, segment.start_joint,
                                                       pin.LOCAL_WORLD_ALIGNED), (6, self.dof))
            offset = x - self._data.oMi[segment.start_joint].translation
        return jacobian[:3] - _skew(offset) @ jacobian[3:]

    @property
    def has_collision_geometry(self) -> bool:
        """Whether clearances come from the URDF's collision geometry (coal) instead of capsules."""
        return self._collision is not None

    def exact_clearances(self, q: ArrayLike, obstacles: Sequence[Obstacle], link_radius: float,
                         link_radii: Mapping[str, float]) -> list[Clearance]:
        """Clearances of the collision geometry to ``obstacles`` (:mod:`.collision_bodies`),
        segment by segment then obstacle by obstacle; the radii inflate the geometry (m)."""
        if self._collision is None:
            raise InvalidProblem(f"robot {self.name!r} was loaded without collision geometry")
        segments = self.segments(q)
        with self._lock:
            self._load(q)
            placements = [pin.SE3(placement) for placement in self._data.oMi]
        return self._collision.clearances(placements, segments, obstacles, link_radius, link_radii)

    def exact_pair(self, q: ArrayLike, index_a: int, index_b: int
                   ) -> tuple[float, FloatArray, FloatArray, FloatArray] | None:
        """Exact ``(d, x, y, n)`` between the collision geometry of segments ``index_a`` and
        ``index_b`` (``n`` from B to A), or ``None`` without geometry on both."""
        if self._collision is None:
            return None
        with self._lock:
            self._load(q)
            placements = [pin.SE3(placement) for placement in self._data.oMi]
        return self._collision.pair(placements, index_a, index_b)

    def _frame_jacobian(self, frame_id: int, rows: int) -> FloatArray:
        """First ``rows`` rows of the frame's ``LOCAL_WORLD_ALIGNED`` Jacobian (v; omega), C order."""
        jacobian = pin.getFrameJacobian(self._model, self._data, frame_id, pin.LOCAL_WORLD_ALIGNED)
        # reshape: eigenpy hands a one-column (1-DoF) matrix back as a vector
        return np.ascontiguousarray(np.reshape(jacobian, (6, self.dof))[:rows])


#: The bundled kinematic model of the Franka Emika Panda (see the comment in the file).
PANDA_URDF = Path(__file__).resolve().parent / "data" / "panda.urdf"
#: The Panda's end-effector: the hand's tool centre point, 0.2104 m beyond the wrist flange axis.
PANDA_EE_FRAME = "panda_hand_tcp"
#: Fingertip frames of the open gripper, 0.04 m either side of the tool centre point along the hand's
#: y axis (the real gripper opens to 0.08 m): every other Panda frame lies on joint 7's axis, so
#: without a point off that axis joint 7 moves no control point and ``Sigma1^`` of Eq. (21) is
#: singular with point references only.
PANDA_FINGERTIPS = (FrameSpec("panda_leftfinger_tip", "panda_hand", (0.0, 0.04, 0.1034)),
                    FrameSpec("panda_rightfinger_tip", "panda_hand", (0.0, -0.04, 0.1034)))
#: The Panda's default control points: the link origins that move (shoulder ``panda_link3``, elbow
#: ``panda_link4``, forearm ``panda_link5``, wrist ``panda_link7``), the flange ``panda_link8`` and
#: the two fingertips (:data:`PANDA_FINGERTIPS`, which make every joint seen).
#: ``panda_link1``/``panda_link2`` sit on joint 1's axis at a fixed height (zero Jacobian) and
#: ``panda_link6`` coincides with ``panda_link5``, so they are left out.
PANDA_CONTROL_FRAMES = ("panda_link3", "panda_link4", "panda_link5", "panda_link7", "panda_link8",
                        "panda_leftfinger_tip", "panda_rightfinger_tip")


def panda_arm(ee_task: str = "position", control_frames: Sequence[str] = PANDA_CONTROL_FRAMES,
              ee_frame: str = PANDA_EE_FRAME, name: str = "panda",
              frames: Sequence[FrameSpec] = (),
              locked_joints: Mapping[str, float] | None = None,
              link_radii: Mapping[str, float] | None = None) -> PinocchioArm:
    """The bundled 7-DoF Franka Panda (position task by default: 4 redundant DoF; pose: 1).

    ``frames`` are added to :data:`PANDA_FINGERTIPS` (one with a fingertip's name replaces it).
    """
    return PinocchioArm(PANDA_URDF, ee_frame=ee_frame, control_frames=control_frames,
                        ee_task=ee_task, name=name, frames=merge_frames(PANDA_FINGERTIPS, frames),
                        locked_joints=locked_joints, link_radii=link_radii)
