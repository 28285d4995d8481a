"""The URDF's visual geometry (``<visual>`` meshes and primitives), posed at ``q``, for the viewer.

Pinocchio reads the visual model (``buildGeomFromUrdf(..., VISUAL)``: meshes by file, relative
paths against the URDF's folder, and boxes, cylinders, spheres, capsules); each becomes a triangle
mesh (trimesh) once, in its own frame, and :meth:`VisualModel.poses` gives every piece's world
pose at ``q`` (position m, rotation as ``wxyz``). The bundled URDFs (planar3, panda) have no
``<visual>``: :func:`visual_model` then returns ``None`` and the viewer draws capsules only. A
mesh file that is missing or cannot be read is left out (the others are drawn) and named in
``skipped``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray

#: Colour of a visual without a URDF material (light grey).
DEFAULT_COLOR = (200, 200, 200)


@dataclass(frozen=True, eq=False)
class VisualPiece:
    """One ``<visual>``: its triangles in its own frame (m) and its colour."""

    name: str
    vertices: FloatArray        # (V, 3)
    faces: np.ndarray           # (F, 3) int
    color: tuple[int, int, int]
    opacity: float | None


@dataclass(eq=False)
class VisualModel:
    """The visual pieces of a URDF and the kinematics that place them."""

    pieces: tuple[VisualPiece, ...]
    model: Any
    geometry: Any
    indices: tuple[int, ...]                 # geometry-object index of each piece
    skipped: tuple[str, ...] = ()
    _data: Any = field(default=None, repr=False)
    _geometry_data: Any = field(default=None, repr=False)

    def poses(self, q: ArrayLike) -> list[tuple[FloatArray, FloatArray]]:
        """``(position (3,), wxyz (4,))`` of every piece at ``q`` (rad), world frame."""
        import pinocchio as pin

        if self._data is None:
            self._data = self.model.createData()
            self._geometry_data = pin.GeometryData(self.geometry)
        pin.forwardKinematics(self.model, self._data, np.asarray(q, dtype=np.float64))
        pin.updateGeometryPlacements(self.model, self._data, self.geometry, self._geometry_data)
        poses = []
        for index in self.indices:
            placement = self._geometry_data.oMg[index]
            x, y, z, w = pin.Quaternion(placement.rotation).coeffs()
            poses.append((np.array(placement.translation), np.array([w, x, y, z])))
        return poses


def _mesh_of(geometry_object: Any) -> Any:
    """A trimesh of one Pinocchio geometry object (None: a shape this viewer does not draw)."""
    import trimesh

    shape = geometry_object.geometry
    kind = type(shape).__name__
    if kind == "Box":
        return trimesh.creation.box(extents=2.0 * np.asarray(shape.halfSide))
    if kind == "Cylinder":
        return trimesh.creation.cylinder(radius=shape.radius, height=2.0 * shape.halfLength)
    if kind == "Sphere":
        return trimesh.creation.icosphere(subdivisions=2, radius=shape.radius)
    if kind == "Capsule":
        return trimesh.creation.capsule(height=2.0 * shape.halfLength, radius=shape.radius)
    path = str(getattr(geometry_object, "meshPath", "") or "")
    if path and Path(path).is_file():
        mesh = trimesh.load(path, force="mesh")
        mesh.apply_scale(np.asarray(geometry_object.meshScale, dtype=np.float64))
        return mesh
    return None


def _without_missing_meshes(path: Path) -> tuple[str, list[str]]:
    """The URDF's text without the ``<visual>`` whose mesh file is not there (Pinocchio would
    refuse the whole model), and ``"<link> (<file>)"`` for each one left out."""
    import xml.etree.ElementTree as ElementTree

    tree = ElementTree.parse(path)
    skipped = []
    for link in tree.getroot().iter("link"):
        for visual in list(link.findall("visual")):
            mesh = visual.find("geometry/mesh")
            filename = "" if mesh is None else mesh.get("filename", "")
            if mesh is None or filename.startswith("package://"):
                continue        # primitives; package:// paths are Pinocchio's to resolve
            local = Path(filename.removeprefix("file://"))
            if not (local if local.is_absolute() else path.parent / local).is_file():
                link.remove(visual)
                skipped.append(f"{link.get('name')} ({filename})")
    return ElementTree.tostring(tree.getroot(), encoding="unicode"), skipped


def load_visual_model(urdf_path: str | Path) -> VisualModel | None:
    """The visual model of a URDF file, or ``None`` when it has no ``<visual>`` to draw."""
    import pinocchio as pin

    path = Path(urdf_path)
    model = pin.buildModelFromUrdf(str(path))
    text, skipped = _without_missing_meshes(path)
    try:
        geometry = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL,
                                               package_dirs=[str(path.parent)])
    except (RuntimeError, ValueError):
        return None
    pieces, indices = [], []
    for index, geometry_object in enumerate(geometry.geometryObjects):
        try:
            mesh = _mesh_of(geometry_object)
        except Exception:  # noqa: BLE001 - an unreadable mesh file: draw the others
            mesh = None
        if mesh is None or len(mesh.faces) == 0:
            skipped.append(f"{geometry_object.name} ({geometry_object.meshPath})")
            continue
        rgba = np.asarray(geometry_object.meshColor, dtype=np.float64)
        colored = bool(getattr(geometry_object, "overrideMaterial", False))
        color = tuple(round(255 * c) for c in rgba[:3]) if colored else DEFAULT_COLOR
        opacity = float(rgba[3]) if colored and rgba[3] < 1.0 else None
        pieces.append(VisualPiece(geometry_object.name, np.asarray(mesh.vertices, dtype=np.float64),
                                  np.asarray(mesh.faces), color, opacity))
        indices.append(index)
    if not pieces:
        return None
    return VisualModel(tuple(pieces), model, geometry, tuple(indices), tuple(skipped))


def visual_model(robot_spec: Mapping[str, Any]) -> VisualModel | None:
    """The visual model of a ``[robot]`` description (``kind = "urdf"`` or ``"panda"``; the
    URDF ``path`` absolute, as a trace's scene has it), ``None`` for a planar arm or a URDF
    without visuals."""
    kind = robot_spec.get("kind")
    if kind == "urdf":
        path = Path(str(robot_spec.get("path", "")))
    elif kind == "panda":
        from ..robots import PANDA_URDF
        path = Path(PANDA_URDF)
    else:
        return None
    if not path.is_file():
        return None
    return load_visual_model(path)
