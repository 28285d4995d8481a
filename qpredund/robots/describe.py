"""What a loaded robot model offers, as plain data: joints, limits, frames, points and segments.

``qpredund robots NAME`` prints it (:mod:`qpredund.cli.robots`), so that a user picking a parent
for ``[[robot.frames]]``, a start posture inside the joint limits or a control point does not have
to read the model's Pinocchio structures.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Robot, continuous_joints, locked_joints, segment_names


def describe_robot(robot: Robot) -> dict[str, Any]:
    """The robot as JSON-ready data (angles in rad, velocities in rad/s, lengths in m).

    ``frames``: every frame of a URDF model with its parent joint's name and its type (a planar
    arm has none); ``locked_joints``: joints fixed at a position (not among the DoF).
    """
    continuous = continuous_joints(robot)
    joints = []
    for j, name in enumerate(robot.joint_names):
        joints.append({"name": name, "q_min": float(robot.q_min[j]), "q_max": float(robot.q_max[j]),
                       "qdot_max": float(robot.qdot_max[j]), "continuous": bool(continuous[j])})
    frames: list[dict[str, str]] = []
    model = getattr(robot, "model", None)
    if model is not None:
        for frame in model.frames:
            frames.append({"name": str(frame.name), "joint": str(model.names[frame.parentJoint]),
                           "type": str(frame.type).rsplit(".", 1)[-1]})
    return {
        "name": robot.name, "dof": int(robot.dof), "joints": joints,
        "locked_joints": dict(locked_joints(robot)),
        "ee_point": robot.ee_point, "ee_frame": getattr(robot, "ee_frame", ""),
        "ee_task_size": int(robot.ee_task_size),
        "control_points": list(robot.control_points), "segments": list(segment_names(robot)),
        "link_radii": {k: float(v) for k, v in getattr(robot, "link_radii", {}).items()},
        "frames": frames,
        "q_middle": [float(v) for v in _middle(robot)],
    }


def _middle(robot: Robot) -> np.ndarray:
    """A start posture inside every joint's limits: the middle of a bounded range, 0 for a
    continuous or unbounded one (rad)."""
    low, high = np.asarray(robot.q_min, dtype=np.float64), np.asarray(robot.q_max, dtype=np.float64)
    bounded = np.isfinite(low) & np.isfinite(high)
    return np.where(bounded, 0.5 * (np.where(bounded, low, 0.0) + np.where(bounded, high, 0.0)),
                    0.0)


def format_description(data: dict[str, Any]) -> str:
    """:func:`describe_robot`'s data as the text of ``qpredund robots NAME``."""
    lines = [f"robot {data['name']}: {data['dof']} DoF, end-effector {data['ee_point']!r}"
             + (f" (frame {data['ee_frame']})" if data["ee_frame"] else "")
             + f", task size {data['ee_task_size']}", "", "joints (rad, rad/s):"]
    width = max((len(j["name"]) for j in data["joints"]), default=4)
    for j in data["joints"]:
        extra = "  continuous" if j["continuous"] else ""
        lines.append(f"  {j['name']:<{width}}  [{j['q_min']: .4g}, {j['q_max']: .4g}]  "
                     f"qdot_max {j['qdot_max']:.4g}{extra}")
    lines.append("a start posture inside the limits (q_middle): "
                 + ", ".join(f"{v:.4g}" for v in data["q_middle"]))
    if data["locked_joints"]:
        lines.append("locked joints (not DoF): " + ", ".join(
            f"{k} = {v:g}" for k, v in data["locked_joints"].items()))
    lines.append("control points: " + ", ".join(data["control_points"]))
    lines.append("link segments: " + ", ".join(data["segments"]))
    if data["link_radii"]:
        lines.append("link radii (m): " + ", ".join(f"{k} {v:.3f}"
                                                    for k, v in data["link_radii"].items()))
    if data["frames"]:
        lines.append("frames (name, parent joint, type), for [[robot.frames]] parents and "
                     "control_frames:")
        lines += [f"  {f['name']}  ({f['joint']}, {f['type']})" for f in data["frames"]]
    return "\n".join(lines)
