"""Kinematic robot models: the :class:`Robot` interface, a planar arm and URDF arms via Pinocchio.

:func:`load_robot` builds a robot from a description mapping (a scenario file's ``[robot]`` table,
the server configuration)::

    {"kind": "planar", "link_lengths": [1, 1, 1]}                # + q_min, q_max, qdot_max, name
    {"kind": "urdf", "path": "arm.urdf", "ee_frame": "tool",
     "control_frames": ["link3", "link5"], "ee_task": "position"}  # or "pose", "axis-z"; + name
    {"kind": "panda"}                                           # + ee_task, control_frames, ee_frame, name
    {"kind": "example-robot-data", "model": "ur5"}              # + the keys of "panda"; see catalog.ARMS

Every URDF kind also takes ``frames`` (a list of ``{name, parent, xyz, rpy}`` tables: frames added to
the model, usable as ``ee_frame`` or control frames), ``locked_joints`` (joint name -> position,
m or rad: those joints are removed from the model; see :mod:`qpredund.robots.model_build`) and
``link_radii`` (segment name -> capsule radius, m: the robot's own radii).
``example-robot-data`` needs the optional extra ``qpredund[robots]``; its ``collision_geometry =
"exact"`` measures clearances from the URDF's collision geometry (coal) instead of capsules about the
segments, ``"capsules"`` keeps capsules but fits their radii to that geometry.

Limits are in rad and rad/s. A relative URDF ``path`` is resolved against ``base_dir`` (the
directory of the file the description came from) when given, else the working directory.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ..errors import InvalidScenario
from .base import EE_POINT, Robot
from .catalog import ARMS, package_arm
from .model_build import FrameSpec, frame_specs, srdf_disabled_pairs, urdf_collision_model
from .pinocchio_arm import PANDA_URDF, PinocchioArm, panda_arm
from .planar import PlanarArm

__all__ = ["ARMS", "EE_POINT", "FrameSpec", "PANDA_URDF", "PinocchioArm", "PlanarArm", "Robot",
           "load_robot", "package_arm", "panda_arm"]

_MODEL_OPTIONS = frozenset({"control_frames", "ee_task", "name", "frames", "locked_joints",
                            "link_radii"})
_KEYS: dict[str, tuple[frozenset[str], frozenset[str]]] = {  # kind -> (required, optional)
    "planar": (frozenset({"link_lengths"}), frozenset({"q_min", "q_max", "qdot_max", "name"})),
    "urdf": (frozenset({"path", "ee_frame"}),
             _MODEL_OPTIONS | {"collision_geometry", "package_dirs", "srdf"}),
    "panda": (frozenset(), _MODEL_OPTIONS | {"ee_frame"}),
    "example-robot-data": (frozenset({"model"}), _MODEL_OPTIONS | {"ee_frame", "collision_geometry"}),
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


def _locked(spec: Mapping[str, Any]) -> dict[str, float]:
    value = spec["locked_joints"]
    if not isinstance(value, Mapping):
        raise InvalidScenario(
            f"robot.locked_joints: expected a table of joint name = position, got {value!r}")
    return dict(value)


def _model_options(spec: Mapping[str, Any]) -> dict[str, Any]:
    """The options every Pinocchio kind shares, read from ``spec`` (only the keys it has)."""
    options: dict[str, Any] = {key: _text(spec, key) for key in ("ee_task", "ee_frame", "name")
                               if key in spec}
    if "control_frames" in spec:
        options["control_frames"] = _frame_list(spec)
    if "frames" in spec:
        options["frames"] = frame_specs(spec["frames"], "robot.frames")
    if "locked_joints" in spec:
        options["locked_joints"] = _locked(spec)
    if "link_radii" in spec:
        if not isinstance(spec["link_radii"], Mapping):
            raise InvalidScenario(f"robot.link_radii: expected a table of link = radius (m), "
                                  f"got {spec['link_radii']!r}")
        options["link_radii"] = dict(spec["link_radii"])
    return options


def _planar(spec: Mapping[str, Any], base_dir: Path | None) -> Robot:
    return PlanarArm(spec["link_lengths"], q_min=spec.get("q_min"), q_max=spec.get("q_max"),
                     qdot_max=spec.get("qdot_max"),
                     name=_text(spec, "name") if "name" in spec else "planar")


def _path(spec: Mapping[str, Any], key: str, base_dir: Path | None, value: Any = None) -> Path:
    """A path of the spec (``value`` if given), relative ones against ``base_dir``."""
    text = _text(spec, key) if value is None else value
    if not isinstance(text, str) or not text:
        raise InvalidScenario(f"robot.{key}: expected a non-empty path string, got {text!r}")
    path = Path(text).expanduser()
    return path if path.is_absolute() or base_dir is None else Path(base_dir) / path


def _urdf(spec: Mapping[str, Any], base_dir: Path | None) -> Robot:
    path = _path(spec, "path", base_dir)
    options = _model_options(spec)
    if "srdf" in spec:
        options["disabled_link_pairs"] = srdf_disabled_pairs(str(_path(spec, "srdf", base_dir)))
    if "collision_geometry" in spec:
        options["collision_mode"] = _text(spec, "collision_geometry")
        dirs = spec.get("package_dirs", [])
        if isinstance(dirs, str) or not isinstance(dirs, list):
            raise InvalidScenario(f"robot.package_dirs: expected a list of folders, got {dirs!r}")
        options["collision_model"] = urdf_collision_model(
            path, [str(_path(spec, "package_dirs", base_dir, d)) for d in dirs])
    elif "package_dirs" in spec:
        raise InvalidScenario("robot.package_dirs: only used with collision_geometry")
    return PinocchioArm(path, **options)


def _panda(spec: Mapping[str, Any], base_dir: Path | None) -> Robot:
    return panda_arm(**_model_options(spec))


def _package(spec: Mapping[str, Any], base_dir: Path | None) -> Robot:
    options = _model_options(spec)
    if "collision_geometry" in spec:
        options["collision_geometry"] = _text(spec, "collision_geometry")
    return package_arm(_text(spec, "model"), **options)


_BUILDERS: dict[str, Callable[[Mapping[str, Any], Path | None], Robot]] = {
    "planar": _planar, "urdf": _urdf, "panda": _panda, "example-robot-data": _package}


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
