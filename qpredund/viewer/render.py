"""Drawing the scene in a viser server: the world once, the arm once per frame.

Scene tree (names a test or a user can look for in the browser's scene-tree panel):

* ``/world/obstacles/<id>``: rigid obstacles in brown, flexible ones translucent green (circles
  and spheres as balls, capsules as a cylinder with two ball ends, point clouds as their points;
  a planar circle is drawn as a ball in the drawing plane);
* ``/world/path`` (the end-effector path through the waypoints, grey) and ``/world/target`` (the
  end-effector's desired point of the current frame, a gold ball), ``/world/ee_trace`` (where the
  end-effector has been so far, dark blue);
* ``/arm/<segment>``: each link segment as a capsule of the collision radius (a thin one when the
  radius is 0), steel blue (translucent when the URDF's visual meshes are drawn as well);
* ``/visual/<name>``: the URDF's ``<visual>`` meshes and primitives (:mod:`.meshes`), where the
  robot has them, in their URDF colours;
* ``/references``: one magenta arrow per control point, its reference velocity ``Xd_i``
  (:data:`ARROW_SECONDS` s of motion: 1 m/s is drawn 0.5 m long);
* ``/witnesses``: each binding damper row (red) or impact row (orange) as the segment between the
  closest link point and obstacle point, with a label giving the clearance in cm.

Every update of a frame is sent atomically (``server.atomic()``): no half-drawn arm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..arrays import FloatArray
from ..geometry import Capsule, Obstacle, PointCloud
from .frames import ArmFrame, lift

if TYPE_CHECKING:
    from .meshes import VisualModel

RIGID_COLOR = (139, 90, 43)          # brown
FLEXIBLE_COLOR = (60, 180, 75)       # green, drawn with FLEXIBLE_OPACITY
FLEXIBLE_OPACITY = 0.45
ARM_COLOR = (70, 130, 180)           # steel blue
REFERENCE_COLOR = (200, 0, 200)      # magenta
DAMPER_COLOR = (220, 20, 20)         # red
IMPACT_COLOR = (255, 140, 0)         # orange
PATH_COLOR = (120, 120, 120)
TARGET_COLOR = (230, 180, 0)
EE_TRACE_COLOR = (20, 40, 120)
#: Opacity of the link capsules when the URDF's visual meshes are drawn too.
VISUAL_CAPSULE_OPACITY = 0.3
#: Reference arrows show this many seconds of motion at ``Xd_i`` (m per m/s).
ARROW_SECONDS = 0.5


def thin_radius_for(segments) -> float:
    """Display radius (m) of thin things (rods of radius 0, lines, arrow shafts): 0.8 % of the
    arm's length, so that a 3 m planar arm and a 1 m Panda look alike; at least 4 mm."""
    reach = sum(float(np.linalg.norm(np.asarray(b) - np.asarray(a))) for _, a, b in segments)
    return max(0.004, 0.008 * reach)


def quaternion_z_to(direction: FloatArray) -> FloatArray:
    """``wxyz`` of the shortest rotation taking ``+z`` to the unit vector along ``direction``."""
    d = np.asarray(direction, dtype=np.float64)
    norm = float(np.linalg.norm(d))
    if norm < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    d = d / norm
    z = np.array([0.0, 0.0, 1.0])
    w = 1.0 + float(d @ z)
    if w < 1e-9:                      # opposite: half a turn about x
        return np.array([0.0, 1.0, 0.0, 0.0])
    axis = np.cross(z, d)
    quaternion = np.array([w, *axis])
    return quaternion / np.linalg.norm(quaternion)


@dataclass
class _Capsule:
    cylinder: Any
    ends: tuple[Any, Any]
    length: float


@dataclass
class SceneView:
    """The drawing of one scene in ``server`` (a ``viser.ViserServer``)."""

    server: Any
    link_radius: float = 0.0
    thin_radius: float = 0.01
    _links: dict[str, _Capsule] = field(default_factory=dict)
    _dynamic: list[Any] = field(default_factory=list)
    _ee_points: list[FloatArray] = field(default_factory=list)
    obstacle_nodes: list[str] = field(default_factory=list)
    capsule_opacity: float | None = None
    _visuals: list[Any] = field(default_factory=list)

    # -- the world -----------------------------------------------------------------------------

    def show_obstacles(self, obstacles: Sequence[Obstacle]) -> None:
        """Draw ``obstacles`` (replacing any drawn before)."""
        scene = self.server.scene
        for name in self.obstacle_nodes:
            for suffix in ("", "_end0", "_end1"):
                scene.remove_by_name(name + suffix)
        self.obstacle_nodes = []
        for index, obstacle in enumerate(obstacles):
            name = f"/world/obstacles/{obstacle.id or f'obstacle{index}'}"
            color = FLEXIBLE_COLOR if obstacle.flexible else RIGID_COLOR
            opacity = FLEXIBLE_OPACITY if obstacle.flexible else None
            if isinstance(obstacle, PointCloud):        # its points, at their ball size
                scene.add_point_cloud(name, np.array([lift(p) for p in obstacle.points]), color,
                                      point_size=max(2.0 * obstacle.radius, self.thin_radius),
                                      point_shape="circle")
            elif isinstance(obstacle, Capsule):
                self._capsule(name, lift(obstacle.a), lift(obstacle.b), obstacle.radius, color,
                              opacity)
            else:
                scene.add_icosphere(name, radius=max(obstacle.radius, 1e-3), color=color,
                                    opacity=opacity, subdivisions=3,
                                    position=tuple(lift(obstacle.center)))
            self.obstacle_nodes.append(name)

    def show_path(self, waypoints: FloatArray, samples: FloatArray | None = None) -> None:
        """The end-effector path: ``samples`` (K, dim) when given, else the waypoint polyline."""
        points = np.array([lift(p) for p in (samples if samples is not None else waypoints)])
        if len(points) >= 2:
            segments = np.stack([points[:-1], points[1:]], axis=1)
            self.server.scene.add_line_segments("/world/path", segments, PATH_COLOR,
                                                thickness=self.thin_radius * 0.6)
        self.target = self.server.scene.add_icosphere(
            "/world/target", radius=self.thin_radius * 1.5, color=TARGET_COLOR,
            position=tuple(points[0]) if len(points) else (0.0, 0.0, 0.0))

    def set_target(self, point: FloatArray) -> None:
        self.target.position = tuple(lift(point))

    def frame_camera(self, points: FloatArray) -> None:
        """Point the initial camera (and "Reset View") at the box around ``points`` (K, 3), m,
        from the front-right and above, far enough to see all of it."""
        points = np.asarray(points, dtype=np.float64)
        low, high = points.min(axis=0), points.max(axis=0)
        center = 0.5 * (low + high)
        size = max(float(np.linalg.norm(high - low)), 0.2)
        camera = self.server.initial_camera
        camera.look_at = tuple(center)
        camera.position = tuple(center + size * np.array([-0.4, -0.9, 0.45]))

    def show_visual(self, visual: VisualModel) -> None:
        """Add the URDF's visual pieces (posed by :meth:`show_frame`); the capsules turn
        translucent so that both the meshes and the collision model show."""
        scene = self.server.scene
        self.capsule_opacity = VISUAL_CAPSULE_OPACITY
        self._visuals = [scene.add_mesh_simple(f"/visual/{piece.name}", piece.vertices,
                                               piece.faces, color=piece.color,
                                               opacity=piece.opacity)
                         for piece in visual.pieces]

    @property
    def visual_names(self) -> tuple[str, ...]:
        return tuple(handle.name for handle in self._visuals)

    # -- the arm -------------------------------------------------------------------------------

    def show_frame(self, frame: ArmFrame, *, target: FloatArray | None = None,
                   ee_history: FloatArray | None = None,
                   visual_poses: Sequence[tuple[FloatArray, FloatArray]] = ()) -> None:
        """Draw the arm, its reference arrows and witnesses for ``frame`` (and move the target,
        and redraw the end-effector's trace from ``ee_history`` (K, 3) when given)."""
        radius = self.link_radius if self.link_radius > 0 else self.thin_radius
        scene = self.server.scene
        with self.server.atomic():
            for name, start, end in frame.segments:
                self._place_link(name, start, end, radius)
            for handle, (position, wxyz) in zip(self._visuals, visual_poses):
                handle.position = tuple(position)
                handle.wxyz = tuple(wxyz)
            for handle in self._dynamic:
                handle.remove()
            self._dynamic = []
            if frame.references:
                arrows = np.array([[position, position + ARROW_SECONDS * velocity]
                                   for _, position, velocity in frame.references])
                self._dynamic.append(scene.add_arrows(
                    "/references", arrows, REFERENCE_COLOR, shaft_radius=self.thin_radius * 0.4,
                    head_radius=self.thin_radius, head_length=self.thin_radius * 2.0))
            for witness in frame.witnesses:
                color = DAMPER_COLOR if witness.kind == "damper" else IMPACT_COLOR
                name = f"/witnesses/{witness.kind}_{witness.segment}_{witness.obstacle}"
                self._dynamic.append(scene.add_line_segments(
                    name, np.array([[witness.on_link, witness.on_obstacle]]), color,
                    thickness=self.thin_radius * 1.6))
                self._dynamic.append(scene.add_label(
                    f"{name}_label", witness.label,
                    position=tuple(witness.on_obstacle)))
            if target is not None:
                self.set_target(target)
            if ee_history is not None and len(ee_history) >= 2:
                segments = np.stack([ee_history[:-1], ee_history[1:]], axis=1)
                self._dynamic.append(scene.add_line_segments(
                    "/world/ee_trace", segments, EE_TRACE_COLOR,
                    thickness=self.thin_radius * 0.5))

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(self._links)

    def _place_link(self, name: str, start: FloatArray, end: FloatArray, radius: float) -> None:
        length = float(np.linalg.norm(end - start))
        link = self._links.get(name)
        if link is None or abs(link.length - length) > 1e-4:
            if link is not None:
                for handle in (link.cylinder, *link.ends):
                    handle.remove()
            cylinder, ends = self._capsule(f"/arm/{name}", start, end, radius, ARM_COLOR,
                                           self.capsule_opacity)
            self._links[name] = _Capsule(cylinder, ends, length)
            return
        link.cylinder.position = tuple(0.5 * (start + end))
        link.cylinder.wxyz = tuple(quaternion_z_to(end - start))
        link.ends[0].position = tuple(start)
        link.ends[1].position = tuple(end)

    def _capsule(self, name: str, a: FloatArray, b: FloatArray, radius: float,
                 color: tuple[int, int, int], opacity: float | None) -> tuple[Any, tuple[Any, Any]]:
        scene = self.server.scene
        radius = max(radius, 1e-3)
        length = float(np.linalg.norm(b - a))
        cylinder = scene.add_cylinder(name, radius=radius, height=max(length, 1e-6), color=color,
                                      opacity=opacity, position=tuple(0.5 * (a + b)),
                                      wxyz=tuple(quaternion_z_to(b - a)))
        ends = tuple(scene.add_icosphere(f"{name}_end{i}", radius=radius, color=color,
                                         opacity=opacity, subdivisions=2, position=tuple(p))
                     for i, p in enumerate((a, b)))
        return cylinder, ends
