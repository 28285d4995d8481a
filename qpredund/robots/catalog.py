"""Arms by name from the ``example-robot-data`` package (the optional extra ``qpredund[robots]``).

The package's own loader (``example_robot_data.load_full``, from ``example-robot-data-loaders``)
reads the vendor URDF with its meshes and SRDF; qpredund then checks the joints, adds frames, locks
joints and picks control points as for any URDF (:class:`~qpredund.robots.pinocchio_arm.PinocchioArm`).

:data:`ARMS` gives each supported arm its defaults, chosen so that the default control points see
every joint (a point off the last joint's axis: a fingertip, or a tool point added on the flange),
which makes ``Sigma1^`` of Eq. (21) positive definite with point references only:

==============  ==========================  ==========================================================
model           end-effector frame          default control frames (+ added frames, locked joints)
==============  ==========================  ==========================================================
ur5, ur10,      ``tool0`` (the flange)      forearm_link, wrist_1_link, wrist_2_link, wrist_3_link,
ur5_limited,                                tool_left, tool_right (added: 0.04 m either side of the
ur10_limited                                flange axis along tool0's y, where a tool's jaws sit)
panda           ``panda_hand_tcp``          panda_link3, 4, 5, 7, 8, panda_leftfinger_tip,
                                            panda_rightfinger_tip (added: 0.04 m either side of the
                                            tcp); fingers locked open: panda_finger_joint1 = 0.04,
                                            panda_finger_joint2 = 0.04 (7 DoF)
kinova          ``j2s6s200_end_effector``   j2s6s200_link_3, 4, 5, 6, j2s6s200_link_finger_tip_1, 2
                                            (Jaco 2, 6 DoF; joints 1, 4, 6 continuous)
xarm7           ``link_eef``                link3, link4, link5, link6, tool_left, tool_right (added:
                                            0.04 m either side of link_eef along its y)
==============  ==========================  ==========================================================

A configuration's ``ee_frame``, ``control_frames`` and ``locked_joints`` replace these defaults
(``locked_joints = {}`` unlocks the Panda's fingers: 9 DoF); its ``frames`` are added to the
default frames (one with a default frame's name replaces it).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import pinocchio as pin

from ..errors import InvalidScenario
from .model_build import FrameSpec, merge_frames, srdf_disabled_pairs
from .pinocchio_arm import PANDA_CONTROL_FRAMES, PANDA_EE_FRAME, PANDA_FINGERTIPS, PinocchioArm

#: pip install line of the optional extra that brings the package.
EXTRA = "pip install 'qpredund[robots]'"


@dataclass(frozen=True)
class ArmDefaults:
    """What a named arm gets when the configuration leaves it out."""

    ee_frame: str
    control_frames: tuple[str, ...]
    frames: tuple[FrameSpec, ...] = ()
    locked_joints: Mapping[str, float] = field(default_factory=dict)


def _flange_points(parent: str) -> tuple[FrameSpec, ...]:
    return (FrameSpec("tool_left", parent, (0.0, 0.04, 0.0)),
            FrameSpec("tool_right", parent, (0.0, -0.04, 0.0)))


_UR = ArmDefaults("tool0", ("forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link",
                            "tool_left", "tool_right"), _flange_points("tool0"))

#: The supported arms (example-robot-data names) and their defaults (table in the module docstring).
ARMS: dict[str, ArmDefaults] = {
    "ur5": _UR, "ur5_limited": _UR, "ur10": _UR, "ur10_limited": _UR,
    "panda": ArmDefaults(PANDA_EE_FRAME, PANDA_CONTROL_FRAMES, PANDA_FINGERTIPS,
                         {"panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}),
    "kinova": ArmDefaults("j2s6s200_end_effector",
                          ("j2s6s200_link_3", "j2s6s200_link_4", "j2s6s200_link_5",
                           "j2s6s200_link_6", "j2s6s200_link_finger_tip_1",
                           "j2s6s200_link_finger_tip_2")),
    "xarm7": ArmDefaults("link_eef", ("link3", "link4", "link5", "link6", "tool_left", "tool_right"),
                         _flange_points("link_eef")),
}


@dataclass(frozen=True)
class LoadedArm:
    """What the package's loader gives: the model, its collision geometry and the file paths."""

    model: pin.Model
    collision_model: pin.GeometryModel
    urdf_path: str
    srdf_path: str | None


def load_package_arm(model: str) -> LoadedArm:
    """Load arm ``model`` through ``example_robot_data.load_full`` (raises InvalidScenario)."""
    if model not in ARMS:
        raise InvalidScenario(f"robot.model: unsupported arm {model!r} "
                              f"(supported: {', '.join(ARMS)})")
    try:
        import example_robot_data
    except ImportError:
        raise InvalidScenario(
            f"robot.kind 'example-robot-data' needs the package example-robot-data ({EXTRA})"
        ) from None
    robot, _q0, urdf_path, srdf_path = example_robot_data.load_full(model)
    return LoadedArm(robot.model, robot.collision_model, str(urdf_path),
                     None if not srdf_path else str(srdf_path))


def package_arm(model: str, *, ee_frame: str | None = None,
                control_frames: Sequence[str] | None = None, ee_task: str = "position",
                name: str | None = None, frames: Sequence[FrameSpec] = (),
                locked_joints: Mapping[str, float] | None = None,
                collision_geometry: str | None = None,
                link_radii: Mapping[str, float] | None = None,
                loaded: LoadedArm | None = None) -> PinocchioArm:
    """Arm ``model`` of example-robot-data with :data:`ARMS` defaults for what is left ``None``.

    ``collision_geometry``: ``"exact"``: clearances from the URDF's collision geometry (convex
    hulls, coal) instead of capsules about the segments; ``"capsules"``: capsules about the
    segments with radii fitted to that geometry (``PinocchioArm.link_radii``); ``None``: neither.
    ``loaded`` (from :func:`load_package_arm`) saves loading the package's files again.
    """
    loaded = load_package_arm(model) if loaded is None else loaded
    defaults = ARMS[model]
    return PinocchioArm(
        loaded.model, ee_frame=defaults.ee_frame if ee_frame is None else ee_frame,
        control_frames=defaults.control_frames if control_frames is None else control_frames,
        ee_task=ee_task, name=model if name is None else name,
        frames=merge_frames(defaults.frames, frames),
        locked_joints=defaults.locked_joints if locked_joints is None else locked_joints,
        collision_model=(None if collision_geometry is None
                         else pin.GeometryModel(loaded.collision_model)),
        collision_mode=collision_geometry or "exact",
        disabled_link_pairs=() if loaded.srdf_path is None else srdf_disabled_pairs(loaded.srdf_path),
        link_radii=link_radii)
