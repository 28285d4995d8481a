"""Kinematic robot models: the :class:`Robot` interface, a planar arm and URDF arms via Pinocchio.

:func:`load_robot` builds a robot from a description mapping (a scenario file's ``[robot]`` table,
the server configuration)::

    {"kind": "planar", "link_lengths": [1, 1, 1]}                # + q_min, q_max, qdot_max, name
    {"kind": "urdf", "path": "arm.urdf", "ee_frame": "tool",
     "control_frames": ["link3", "link5"], "ee_task": "position"}  # or "pose", "axis-z"; + name
    {"kind": "panda"}                                           # + ee_task, control_frames, ee_frame, name

Limits are in rad and rad/s. A relative URDF ``path`` is resolved against ``base_dir`` (the
directory of the file the description came from) when given, else the working directory.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Mapping

from ..errors import InvalidScenario
from .base import EE_POINT, Robot, build_problem
from .pinocchio_arm import PANDA_URDF, PinocchioArm, panda_arm
from .planar import PlanarArm

__all__ = ["EE_POINT", "PANDA_URDF", "PinocchioArm", "PlanarArm", "Robot", "build_problem",
           "load_robot", "panda_arm"]

_KEYS: dict[str, tuple[frozenset[str], frozenset[str]]] = {  # kind -> (required, optional)
    "planar": (frozenset({"link_lengths"}), frozenset({"q_min", "q_max", "qdot_max", "name"})),
    "urdf": (frozenset({"path", "ee_frame"}), frozenset({"control_frames", "ee_task", "name"})),
    "panda": (frozenset(), frozenset({"ee_task", "control_frames", "ee_frame", "name"})),
}


def _text(spec: Mapping[str, Any], key: str) -> str:
    value = spec[key]
    if not isinstance(value, str) or not value:
        raise InvalidScenario(f"robot.{key}: expected a non-empty string, got {value!r}")
    return value


def _frame_list(spec: Mapping[str, Any]) -> tuple[str, ...]:
    value = spec["control_frames"]
    if isinstance(value, str) or not all(isinstance(v, str) for v in value):
        raise InvalidScenario(f"robot.control_frames: expected a list of frame names, got {value!r}")
    return tuple(value)


def _planar(spec: Mapping[str, Any], base_dir: Path | None) -> Robot:
    return PlanarArm(spec["link_lengths"], q_min=spec.get("q_min"), q_max=spec.get("q_max"),
                     qdot_max=spec.get("qdot_max"),
                     name=_text(spec, "name") if "name" in spec else "planar")


def _urdf(spec: Mapping[str, Any], base_dir: Path | None) -> Robot:
    path = Path(_text(spec, "path")).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    return PinocchioArm(path, ee_frame=_text(spec, "ee_frame"),
                        control_frames=_frame_list(spec) if "control_frames" in spec else (),
                        ee_task=_text(spec, "ee_task") if "ee_task" in spec else "position",
                        name=_text(spec, "name") if "name" in spec else None)


def _panda(spec: Mapping[str, Any], base_dir: Path | None) -> Robot:
    options: dict[str, Any] = {key: _text(spec, key) for key in ("ee_task", "ee_frame", "name")
                               if key in spec}
    if "control_frames" in spec:
        options["control_frames"] = _frame_list(spec)
    return panda_arm(**options)


_BUILDERS: dict[str, Callable[[Mapping[str, Any], Path | None], Robot]] = {
    "planar": _planar, "urdf": _urdf, "panda": _panda}


def load_robot(spec: Mapping[str, Any], *, base_dir: str | Path | None = None) -> Robot:
    """Build the robot a description mapping names (formats in the module docstring).

    Raises:
        InvalidScenario: not a mapping, a missing or unknown ``kind``, a missing or unknown key
            (typos are errors, not ignored), or any error of the robot's own validation.
    """
    if not isinstance(spec, Mapping):
        raise InvalidScenario(f"robot: expected a table/mapping, got {type(spec).__name__}")
    kind = spec.get("kind")
    if kind not in _KEYS:
        raise InvalidScenario(f"robot.kind: unknown kind {kind!r} (known: {', '.join(_KEYS)})")
    required, optional = _KEYS[kind]
    for key in sorted(required - spec.keys()):
        raise InvalidScenario(f"robot.{key}: required for kind {kind!r}")
    for key in sorted(spec.keys() - required - optional - {"kind"}):
        raise InvalidScenario(
            f"robot.{key}: unknown key for kind {kind!r} "
            f"(known: {', '.join(sorted(required | optional))})")
    return _BUILDERS[kind](spec, None if base_dir is None else Path(base_dir))
