"""A saved run to play back: ``trace.json`` of ``qpredund simulate --out DIR``.

What the viewer reads from it (:meth:`qpredund.simulation.Trace.to_dict`): ``scene`` (robot,
link radius, obstacles and path waypoints, :func:`~qpredund.scenario.scene_table`), and per state
``t`` (s), ``q`` (rad), ``x`` and ``x_desired`` (m); per step ``status``, ``task_scale``,
``active_constraints`` (labels of the binding rows) and ``references`` (``Xd_i`` per control
point, m/s). State ``k = N`` (after the last step) shows the last step's status and rows.

A trace written before the scene was recorded (no ``scene`` key) is refused with a message that
says to re-run ``qpredund simulate``. Every problem names the file and the key
(:class:`~qpredund.errors.InvalidScenario`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ..errors import InvalidScenario
from ..geometry import Obstacle
from ..robots import Robot, load_robot
from ..scenario import parse_obstacles
from .frames import ArmFrame, arm_frame


@dataclass(frozen=True, eq=False)
class Recording:
    """A loaded trace: the scene and the per-state arrays (see the module docstring)."""

    name: str
    label: str                         # method (+ solver)
    robot: Robot
    robot_spec: Mapping[str, Any]      # the scene's [robot] table (for the URDF's visual meshes)
    obstacles: tuple[Obstacle, ...]
    link_radius: float
    t: FloatArray                      # (N+1,) s
    q: FloatArray                      # (N+1, dof) rad
    x: FloatArray                      # (N+1, dim) m
    x_desired: FloatArray              # (N+1, dim) m
    status: tuple[str, ...]            # (N,)
    task_scale: FloatArray             # (N,)
    active: tuple[tuple[str, ...], ...]            # (N,)
    references: tuple[Mapping[str, FloatArray], ...]  # (N,)

    @property
    def frames(self) -> int:
        """Number of states, ``N + 1``."""
        return int(self.q.shape[0])

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if self.frames > 1 else 0.0

    def step_index(self, k: int) -> int:
        """The step whose outcome state ``k`` shows (the last step for ``k = N``)."""
        return max(0, min(k, len(self.status) - 1))

    def frame(self, k: int) -> ArmFrame:
        """What to draw at state ``k``."""
        step = self.step_index(k)
        references = self.references[step] if self.references else {}
        active = self.active[step] if self.active else ()
        return arm_frame(self.robot, self.q[k], obstacles=self.obstacles,
                         link_radius=self.link_radius, references=references, active=active)

    def caption(self, k: int) -> str:
        """One line about state ``k``: time, status, task scale, binding collision rows."""
        step = self.step_index(k)
        status = self.status[step] if self.status else "-"
        scale = float(self.task_scale[step]) if self.task_scale.size else 1.0
        rows = self.active[step] if self.active else ()
        kinds = sorted({label.split(":", 1)[0] for label in rows})
        return (f"frame {k}/{self.frames - 1}  t = {self.t[k]:.2f} s  status {status}  "
                f"task scale {scale:.3g}  active rows: {', '.join(kinds) or 'none'}")


def _array(data: Mapping[str, Any], key: str, source: str, ndim: int) -> FloatArray:
    try:
        value = np.asarray(data[key], dtype=np.float64)
    except KeyError:
        raise InvalidScenario(f"{source}: {key}: missing") from None
    except (TypeError, ValueError) as exc:
        raise InvalidScenario(f"{source}: {key}: not numeric ({exc})") from None
    if value.ndim != ndim or not np.isfinite(value).all():
        raise InvalidScenario(f"{source}: {key}: expected a finite {ndim}-D array, got shape "
                              f"{value.shape}")
    return value


def parse_recording(data: Mapping[str, Any], source: str = "trace") -> Recording:
    """A :class:`Recording` from the mapping of a ``trace.json``."""
    if not isinstance(data, Mapping):
        raise InvalidScenario(f"{source}: expected a JSON object")
    scene = data.get("scene")
    if not isinstance(scene, Mapping) or "robot" not in scene:
        raise InvalidScenario(
            f"{source}: scene: missing (a trace from before the viewer; re-run "
            f"`qpredund simulate ... --out DIR` to record the robot and the obstacles)")
    try:
        robot = load_robot(scene["robot"])
        obstacles = parse_obstacles(scene.get("obstacles", []), robot)
    except InvalidScenario as exc:
        raise InvalidScenario(f"{source}: scene.{exc}") from None
    link_radius = float(scene.get("link_radius", 0.0))
    t = _array(data, "t", source, 1)
    q = _array(data, "q", source, 2)
    if q.shape != (t.size, robot.dof):
        raise InvalidScenario(f"{source}: q: shape {q.shape}, expected ({t.size}, {robot.dof})")
    x = _array(data, "x", source, 2)
    x_desired = _array(data, "x_desired", source, 2)
    steps = t.size - 1
    status = tuple(str(s) for s in data.get("status", []))
    task_scale = np.asarray(data.get("task_scale", []), dtype=np.float64)
    active = tuple(tuple(str(label) for label in labels)
                   for labels in data.get("active_constraints", []))
    references = tuple({str(p): np.asarray(v, dtype=np.float64) for p, v in step.items()}
                       for step in data.get("references", []))
    for key, value in (("status", status), ("task_scale", task_scale), ("active_constraints",
                       active), ("references", references)):
        if len(value) not in (0, steps):
            raise InvalidScenario(f"{source}: {key}: {len(value)} entries for {steps} steps")
    summary = data.get("summary", {}) if isinstance(data.get("summary"), Mapping) else {}
    method = str(summary.get("method", ""))
    solver = summary.get("solver")
    return Recording(name=str(summary.get("scenario", Path(source).stem)),
                     label=f"{method}+{solver}" if solver else method, robot=robot,
                     robot_spec=dict(scene["robot"]),
                     obstacles=obstacles, link_radius=link_radius, t=t, q=q, x=x,
                     x_desired=x_desired, status=status, task_scale=task_scale, active=active,
                     references=references)


def load_recording(path: str | Path) -> Recording:
    """The :class:`Recording` of a ``trace.json`` file (or of the ``trace.json`` in a folder)."""
    path = Path(path)
    if path.is_dir():
        path = path / "trace.json"
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise InvalidScenario(f"trace: cannot read {str(path)!r} ({exc.strerror or exc})") from None
    except json.JSONDecodeError as exc:
        raise InvalidScenario(f"{path.name}: not valid JSON ({exc})") from None
    return parse_recording(data, str(path))
