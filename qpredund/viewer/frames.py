"""What the viewer draws for one state of the arm, in 3-D world coordinates (m), without a viewer.

A planar arm works in its own ``(x, y)`` plane (the paper's figures: ``y`` up); it is drawn in the
vertical ``x``-``z`` plane of the 3-D scene, ``(x, y) -> (x, 0, y)``, so that "up" stays up in the
browser (z-up). Spatial robots are drawn as they are.

For a state ``q`` (rad) :func:`arm_frame` gives the link segments (the capsules the collision rows
see, radius ``link_radius``), the control points with their reference velocities ``Xd_i`` (m/s; an
arrow from the point, one metre per m/s scaled by the caller), the end-effector, and a *witness*
for every binding collision row: the closest pair of points of the link segment and the obstacle
surface, with the signed clearance ``d`` (m) of :func:`~qpredund.geometry.segment_proximity`.
Binding rows are named by their labels, ``"damper:<segment>/<obstacle>"`` (rigid, the velocity
damper) and ``"impact:<segment>/<obstacle>"`` (flexible, the impact-speed limit); other labels
(position, acceleration rows) have no witness in space.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..arrays import FloatArray
from ..geometry import Obstacle, segment_proximity
from ..robots import Robot

#: Row kinds that have a witness segment (see the module docstring).
WITNESS_KINDS = ("damper", "impact")


def lift(point: ArrayLike) -> FloatArray:
    """A workspace point (2,) or (3,), m, as a 3-D scene point: planar ``(x, y) -> (x, 0, y)``."""
    p = np.asarray(point, dtype=np.float64)
    if p.shape == (2,):
        return np.array([p[0], 0.0, p[1]])
    if p.shape == (3,):
        return p.copy()
    raise ValueError(f"point: expected 2 or 3 coordinates, got shape {p.shape}")


def lift_vector(vector: ArrayLike) -> FloatArray:
    """A workspace vector (velocity), lifted like :func:`lift` (the map is linear)."""
    return lift(vector)


@dataclass(frozen=True)
class Witness:
    """A binding collision row drawn as the segment between its closest points."""

    kind: str                  # "damper" or "impact"
    segment: str
    obstacle: str
    on_link: FloatArray        # (3,) m, on the link's axis
    on_obstacle: FloatArray    # (3,) m, on the obstacle's surface
    distance: float            # m, signed clearance (link radius included)

    @property
    def label(self) -> str:
        return f"{self.kind} {self.segment}/{self.obstacle}: {self.distance * 100:.1f} cm"


@dataclass(frozen=True)
class ArmFrame:
    """One state to draw; every point is 3-D (m), every velocity m/s."""

    segments: tuple[tuple[str, FloatArray, FloatArray], ...]
    ee: FloatArray
    references: tuple[tuple[str, FloatArray, FloatArray], ...]   # (point, position, Xd_i)
    witnesses: tuple[Witness, ...]


def witnesses(robot: Robot, q: ArrayLike, obstacles: Sequence[Obstacle], link_radius: float,
              labels: Iterable[str]) -> tuple[Witness, ...]:
    """The witnesses of the ``damper``/``impact`` rows among ``labels`` at ``q``.

    A label naming a segment or obstacle the scene does not have is skipped (a live server may
    work with obstacles the viewer was not told about).
    """
    by_id = {o.id: o for o in obstacles}
    wanted = []
    for label in labels:
        kind, _, rest = label.partition(":")
        segment, _, obstacle_id = rest.partition("/")
        if kind in WITNESS_KINDS and obstacle_id in by_id:
            wanted.append((kind, segment, obstacle_id))
    if not wanted:
        return ()
    segments = {name: (start, end) for name, start, end in robot.segments(q)}
    found = []
    for kind, segment, obstacle_id in wanted:
        if segment not in segments:
            continue
        start, end = segments[segment]
        proximity = segment_proximity(start, end, by_id[obstacle_id], link_radius)
        found.append(Witness(kind, segment, obstacle_id, lift(proximity.point_on_link),
                             lift(proximity.point_on_obstacle), float(proximity.distance)))
    return tuple(found)


def arm_frame(robot: Robot, q: ArrayLike, *, obstacles: Sequence[Obstacle] = (),
              link_radius: float = 0.0, references: Mapping[str, ArrayLike] | None = None,
              active: Iterable[str] = ()) -> ArmFrame:
    """Everything to draw for state ``q`` (rad); see the module docstring."""
    q = np.asarray(q, dtype=np.float64)
    segments = tuple((name, lift(start), lift(end)) for name, start, end in robot.segments(q))
    positions = robot.point_positions(q)
    refs = []
    for point, velocity in (references or {}).items():
        if point in positions:
            refs.append((point, lift(positions[point]), lift_vector(velocity)))
    ee = lift(robot.ee_pose(q)[:robot.workspace_dim])
    return ArmFrame(segments=segments, ee=ee, references=tuple(refs),
                    witnesses=witnesses(robot, q, obstacles, link_radius, active))
