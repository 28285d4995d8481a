"""Building the Pinocchio model of an arm as the user describes it: joints checked, frames added, joints
locked.

The steps, in this order (each a function on a ``pin.Model``; none needs a URDF file):

1. :func:`check_joints`: every joint is a 1-DoF revolute or prismatic joint, or a *continuous*
   (unbounded revolute) joint, which Pinocchio stores as ``(cos theta, sin theta)`` (``nq = 2``,
   ``nv = 1``: ``JointModelRUB*``). Floating, spherical, planar and other multi-DoF joints are
   rejected with a message naming the joint and its type.
2. :func:`add_frames`: frames from the configuration (:class:`FrameSpec`, a ``[[robot.frames]]``
   table) are added as operational frames fixed to a parent frame, at ``xyz`` (m) and ``rpy`` (rad,
   the URDF convention ``R = Rz(yaw) Ry(pitch) Rx(roll)``) in the parent frame's axes.
3. :func:`lock_joints`: joints held at a fixed position (m or rad) are removed with
   ``pin.buildReducedModel``; the frames on them (fingers, tool points) stay, fixed to the nearest
   active joint at the locked posture. Frames are added before locking so that a tool point may hang
   on a locked finger.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..arrays import FloatArray
from ..errors import InvalidScenario


@dataclass(frozen=True)
class FrameSpec:
    """A frame to add: ``name``, fixed to frame ``parent`` at ``xyz`` (m) and ``rpy`` (rad)."""

    name: str
    parent: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def from_mapping(cls, table: Any, where: str) -> FrameSpec:
        """Read ``{name, parent, xyz?, rpy?}`` (raises InvalidScenario naming ``where`` and the key)."""
        if not isinstance(table, Mapping):
            raise InvalidScenario(f"{where}: expected a table with name, parent, xyz, rpy")
        unknown = sorted(set(table) - {"name", "parent", "xyz", "rpy"})
        if unknown:
            raise InvalidScenario(f"{where}.{unknown[0]}: unknown key (known: name, parent, xyz, rpy)")
        texts = {}
        for key in ("name", "parent"):
            value = table.get(key)
            if not isinstance(value, str) or not value:
                raise InvalidScenario(f"{where}.{key}: required, a non-empty string, got {value!r}")
            texts[key] = value
        triples: dict[str, tuple[float, float, float]] = {}
        for key in ("xyz", "rpy"):
            value = table.get(key, (0.0, 0.0, 0.0))
            if (isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 3
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                               and math.isfinite(v) for v in value)):
                raise InvalidScenario(f"{where}.{key}: expected 3 finite numbers, got {value!r}")
            triples[key] = (float(value[0]), float(value[1]), float(value[2]))
        return cls(texts["name"], texts["parent"], triples["xyz"], triples["rpy"])


def frame_specs(value: Any, where: str) -> tuple[FrameSpec, ...]:
    """``[[robot.frames]]`` tables as :class:`FrameSpec` values (raises InvalidScenario)."""
    if isinstance(value, (Mapping, str, bytes)) or not isinstance(value, Sequence):
        raise InvalidScenario(f"{where}: expected an array of tables ([[robot.frames]])")
    return tuple(FrameSpec.from_mapping(table, f"{where}[{index}]")
                 for index, table in enumerate(value))


def is_continuous(joint: Any) -> bool:
    """True for an unbounded revolute joint (Pinocchio's ``(cos, sin)`` joints: nq = 2, nv = 1)."""
    return int(joint.nq) == 2 and int(joint.nv) == 1


def check_joints(model: pin.Model, owner: str) -> tuple[bool, ...]:
    """Per joint (``q`` order): whether it is continuous. Raises for any other multi-DoF joint."""
    if model.nv < 1:
        raise InvalidScenario(f"{owner}: the model has no moving joint")
    continuous = []
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        if int(joint.nq) == 1 and int(joint.nv) == 1:
            continuous.append(False)
        elif is_continuous(joint):
            continuous.append(True)
        else:
            raise InvalidScenario(
                f"{owner}: joint {model.names[joint_id]!r} of type {joint.shortname()} "
                f"({joint.nv} DoF) is not supported: only 1-DoF revolute, prismatic and continuous "
                "joints are (a fixed-base serial arm: make it a fixed joint in the URDF)")
    return tuple(continuous)


def frame_id(model: pin.Model, frame: str, where: str) -> int:
    """The id of a frame by name; raises naming ``where`` and the known frames when missing or ambiguous."""
    matches = [index for index, f in enumerate(model.frames) if f.name == frame]
    if len(matches) != 1:
        known = ", ".join(sorted({f.name for f in model.frames if f.name != "universe"}))
        problem = "unknown frame" if not matches else "ambiguous frame name (used twice)"
        raise InvalidScenario(f"{where}: {problem} {frame!r} (known: {known})")
    return matches[0]


def add_frames(model: pin.Model, frames: Sequence[FrameSpec], owner: str) -> pin.Model:
    """A copy of ``model`` with ``frames`` added (in order: a frame may hang on an earlier one)."""
    model = pin.Model(model)
    for spec in frames:
        where = f"{owner}.frames.{spec.name}"
        if model.existFrame(spec.name):
            raise InvalidScenario(f"{where}.name: the model already has a frame {spec.name!r}")
        parent_id = frame_id(model, spec.parent, f"{where}.parent")
        parent = model.frames[parent_id]
        offset = pin.SE3(pin.rpy.rpyToMatrix(*spec.rpy), np.array(spec.xyz))
        model.addFrame(pin.Frame(spec.name, parent.parentJoint, parent_id,
                                 parent.placement * offset, pin.FrameType.OP_FRAME))
    return model


def merge_frames(defaults: Sequence[FrameSpec], extra: Sequence[FrameSpec]) -> tuple[FrameSpec, ...]:
    """``defaults`` then ``extra``; a frame of ``extra`` named like a default replaces that default."""
    names = {spec.name for spec in extra}
    return tuple(spec for spec in defaults if spec.name not in names) + tuple(extra)


def configuration(model: pin.Model, angles: FloatArray) -> FloatArray:
    """Pinocchio's configuration (nq,) from one value per velocity DoF (nv,): ``(cos, sin)`` for a
    continuous joint's angle (rad), the value itself otherwise."""
    q = np.empty(model.nq)
    for joint_id in range(1, model.njoints):
        joint = model.joints[joint_id]
        value = angles[joint.idx_v]
        if is_continuous(joint):
            q[joint.idx_q] = math.cos(value)
            q[joint.idx_q + 1] = math.sin(value)
        else:
            q[joint.idx_q] = value
    return q


def lock_joints(model: pin.Model, locked: Mapping[str, float], owner: str,
                geometry: pin.GeometryModel | None = None
                ) -> tuple[pin.Model, pin.GeometryModel | None]:
    """``model`` (and its collision ``geometry``) with the joints of ``locked`` (name -> position,
    m or rad) removed at those positions; the geometry on a removed joint moves to the active one.

    Raises:
        InvalidScenario: an unknown joint, a non-finite value, a value outside the joint's limits,
            or every joint locked.
    """
    if not locked:
        return model, geometry
    angles = np.zeros(model.nv)
    joint_ids = []
    for name, value in locked.items():
        where = f"{owner}.locked_joints.{name}"
        if not model.existJointName(name):
            known = ", ".join(model.names[1:])
            raise InvalidScenario(f"{where}: unknown joint {name!r} (known: {known})")
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise InvalidScenario(f"{where}: expected a finite number (m or rad), got {value!r}")
        joint_id = int(model.getJointId(name))
        joint = model.joints[joint_id]
        if not is_continuous(joint):
            lower = float(model.lowerPositionLimit[joint.idx_q])
            upper = float(model.upperPositionLimit[joint.idx_q])
            if not lower <= value <= upper:
                raise InvalidScenario(f"{where}: {value!r} is outside the joint's limits "
                                      f"[{lower!r}, {upper!r}]")
        angles[joint.idx_v] = float(value)
        joint_ids.append(joint_id)
    if len(joint_ids) >= model.njoints - 1:
        raise InvalidScenario(f"{owner}.locked_joints: every joint is locked; nothing would move")
    reference = configuration(model, angles)
    if geometry is None:
        return pin.buildReducedModel(model, sorted(joint_ids), reference), None
    reduced, reduced_geometry = pin.buildReducedModel(model, geometry, sorted(joint_ids), reference)
    return reduced, reduced_geometry


def srdf_disabled_pairs(path: str) -> tuple[tuple[str, str], ...]:
    """The ``<disable_collisions link1= link2=>`` pairs of an SRDF file (raises InvalidScenario)."""
    import xml.etree.ElementTree as ElementTree

    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError) as exc:
        raise InvalidScenario(f"srdf {path!r}: cannot be read ({exc})") from None
    return tuple((str(e.get("link1")), str(e.get("link2")))
                 for e in root.iter("disable_collisions") if e.get("link1") and e.get("link2"))


def urdf_collision_model(path: str | Path, package_dirs: Sequence[str]) -> pin.GeometryModel:
    """The ``<collision>`` geometry of a URDF (meshes found through ``package_dirs``)."""
    model = pin.buildModelFromUrdf(str(path))
    try:
        return pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION,
                                     package_dirs=list(package_dirs))
    except (RuntimeError, ValueError) as exc:
        raise InvalidScenario(f"urdf path {str(path)!r}: collision geometry cannot be read "
                              f"({exc}; give the mesh folders as package_dirs)") from None
