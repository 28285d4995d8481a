"""Reference velocities ``Xd_i`` of the control points: "a safe direction and a limited speed".

The single source of truth for the ``Xd_i`` of cost (3) (the paper's Eqs. (2)-(3)); the paper gives
no formula, only that each ``Xd_i`` carries "safety direction and limited velocity" of link ``i``,
so both sources it implies are offered:

* :func:`explicit_references`: a chosen direction and magnitude per control point (as for the four
  reference-velocity levels of Figs. 6-7): ``Xd_i = m_i u_i / |u_i|`` (m/s).
* :class:`ReferenceLaw`: computed from the obstacles. For control point ``i`` at ``p_i`` and each
  obstacle ``o`` with signed distance ``d_io`` (m) and unit normal ``n_io`` (from the obstacle
  towards ``p_i``, :func:`~qpredund.geometry.point_proximity`)::

      u_io  = clip((d_influence - d_io) / (d_influence - d_safe), 0, 1)
      v_io  = v_max_i * profile(u_io)                             [m/s]
      Xd_i  = cap(sum_o v_io n_io, v_max_i)                       [m/s]

  ``profile`` is ``linear`` (``u``) or ``smoothstep`` (``3u^2 - 2u^3``, continuous slope at both
  ends of the ramp, so the reference, hence ``qd``, has no kink at ``d_influence``); ``cap`` scales
  a vector longer than ``v_max_i`` down to it. So the speed is 0 ("keep still") outside
  ``d_influence``, grows monotonically as the point approaches, and is the full ``v_max_i`` at or
  inside ``d_safe`` (and in penetration); the direction is away from the nearest obstacle point
  (the resultant when several are near; opposite pulls can cancel). The end-effector point gets no
  reference: its velocity is the constraint ``J_n qd = Xd_n``.

* :meth:`ReferenceLaw.link_references`: the same law at a *moving* control point on every link,
  the point of link segment ``s`` closest to its nearest obstacle (:func:`link_references` for the
  mapping form). For segment ``s`` (axis ``a_s``-``b_s``, radius ``r``), each obstacle's
  segment-obstacle distance ``d_so = dist(axis_s, o) - r`` (the link's surface, the radius
  counted) picks the nearest obstacle ``o*``; at the closest axis point ``p_s`` and with the unit
  normal ``n_s`` from ``o*`` towards ``p_s``::

      Xd_s = v_max * profile(u(d_so*)) * n_s                      [m/s]
      J_s  = robot.segment_point_jacobian(q, s, p_s)              [m/rad]

  one term ``k_s |Xd_s - J_s qd|^2`` of cost (3) per segment that any joint moves (``J_s != 0``),
  named ``link:<segment>``; zero outside ``d_influence`` ("keep still"), as at a control point. This
  is the paper's "reference velocity of link i" taken literally: a link is pushed where it is
  closest to the obstacle, not only at its ends, so a branch under the middle of a long forearm
  is seen although both of its end frames are out of ``d_influence``. The point moves along the
  link as the arm moves; its Jacobian is recomputed at every ``q``.

Flexible obstacles are treated like rigid ones here: the extended workspace they give (brushing at
no more than ``max_impact_speed``) is a matter of the controller's collision rows and the simulation's
contact check, not of the reference direction.

Parameters are validated at construction and raise :class:`~qpredund.errors.InvalidScenario` naming
the field and the value.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike

from .arrays import FloatArray
from .errors import InvalidScenario
from .geometry.distance import check_dimensions, point_proximities, segment_proximity
from .geometry.obstacles import Obstacle
from .robots.base import Robot

#: Speed profiles of the ramp, ``u`` in [0, 1] -> fraction of ``v_max``.
PROFILES = ("linear", "smoothstep")


def _number(value: object, field_name: str, *, positive: bool = False) -> float:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidScenario(f"{field_name}: not a number: {value!r}") from None
    if not np.isfinite(number) or number < 0.0 or (positive and number == 0.0):
        raise InvalidScenario(
            f"{field_name}: must be finite and {'> 0' if positive else '>= 0'}, got {value!r}")
    return number


@dataclass(frozen=True)
class ReferenceLaw:
    """Obstacle-driven reference velocities (formula in the module docstring).

    Attributes:
        d_influence: distance (m) beyond which an obstacle does not push a point.
        d_safe: distance (m), ``0 <= d_safe < d_influence``, at and inside which it pushes at full speed.
        v_max: the speed cap of every control point, m/s (``>= 0``).
        profile: ``"linear"`` or ``"smoothstep"``.
        point_speed_limits: per-point caps (point name -> m/s) replacing ``v_max`` for those points;
            given as a mapping, stored as sorted ``(name, m/s)`` pairs (so the law is hashable).
    """

    d_influence: float
    d_safe: float
    v_max: float
    profile: str = "linear"
    point_speed_limits: Mapping[str, float] | tuple[tuple[str, float], ...] = ()
    _limit_by_point: Mapping[str, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        d_influence = _number(self.d_influence, "reference.d_influence", positive=True)
        d_safe = _number(self.d_safe, "reference.d_safe")
        if not d_safe < d_influence:
            raise InvalidScenario(
                f"reference.d_safe: {d_safe!r} m must be below d_influence = {d_influence!r} m")
        if self.profile not in PROFILES:
            raise InvalidScenario(
                f"reference.profile: unknown profile {self.profile!r} (known: {', '.join(PROFILES)})")
        try:
            given = dict(self.point_speed_limits)
        except (TypeError, ValueError):
            raise InvalidScenario(
                f"reference.point_speed_limits: expected a table of point -> m/s, "
                f"got {self.point_speed_limits!r}") from None
        limits = {str(point): _number(limit, f"reference.point_speed_limits[{point!r}]")
                  for point, limit in given.items()}
        object.__setattr__(self, "d_influence", d_influence)
        object.__setattr__(self, "d_safe", d_safe)
        object.__setattr__(self, "v_max", _number(self.v_max, "reference.v_max"))
        object.__setattr__(self, "point_speed_limits", tuple(sorted(limits.items())))
        object.__setattr__(self, "_limit_by_point", MappingProxyType(limits))

    def speed_limit(self, point: str) -> float:
        """``v_max_i`` of control point ``point``, m/s."""
        return self._limit_by_point.get(point, self.v_max)

    def speed_fraction(self, distance: float) -> float:
        """``profile(u(d))`` in [0, 1] for a signed distance ``d`` (m); non-increasing in ``d``."""
        ramp = (self.d_influence - distance) / (self.d_influence - self.d_safe)
        u = min(1.0, max(0.0, ramp))
        return u if self.profile == "linear" else u * u * (3.0 - 2.0 * u)

    def __call__(self, robot: Robot, q: ArrayLike,
                 obstacles: Iterable[Obstacle]) -> dict[str, FloatArray]:
        """``Xd_i`` (workspace_dim,), m/s, of every control point but the end-effector, at ``q``.

        Raises:
            InvalidScenario: a ``point_speed_limits`` name the robot does not have, or an obstacle
                of the wrong dimension.
            InvalidProblem: a malformed ``q``.
        """
        obstacles = tuple(obstacles)
        check_dimensions(obstacles, robot.workspace_dim, f"robot {robot.name!r}")
        for point in self._limit_by_point:
            if point not in robot.control_points:
                raise InvalidScenario(
                    f"reference.point_speed_limits: unknown control point {point!r} of robot "
                    f"{robot.name!r} (known: {', '.join(robot.control_points)})")
        positions = robot.point_positions(q)
        names = [point for point in positions if point != robot.ee_point]
        if not names:
            return {}
        # every point at once, obstacle by obstacle: the same sums as point by point
        points = np.array([positions[point] for point in names], dtype=np.float64)
        limits = np.array([self.speed_limit(point) for point in names])
        velocity = np.zeros((len(names), robot.workspace_dim))
        for obstacle in obstacles:
            distance, normal = point_proximities(points, obstacle)
            u = np.clip((self.d_influence - distance) / (self.d_influence - self.d_safe), 0.0, 1.0)
            fraction = u if self.profile == "linear" else u * u * (3.0 - 2.0 * u)
            velocity += (limits * fraction)[:, None] * normal
        speed = np.sqrt(np.einsum("ij,ij->i", velocity, velocity))
        over = speed > limits
        velocity[over] *= (limits[over] / speed[over])[:, None]
        return dict(zip(names, velocity))


@dataclass(frozen=True)
class LinkReference:
    """A reference at the point of a link segment closest to its nearest obstacle.

    Attributes:
        segment: the segment's name (``robot.segments``); the term is named ``link:<segment>``.
        point: the closest point on the segment's axis, world frame, m.
        jacobian: that point's linear-velocity Jacobian (workspace_dim x dof), m/rad.
        velocity: ``Xd_s``, m/s.
        obstacle: the nearest obstacle's id; ``distance``: its clearance to the link's surface, m.
    """

    segment: str
    point: FloatArray
    jacobian: FloatArray
    velocity: FloatArray
    obstacle: str
    distance: float

    @property
    def name(self) -> str:
        return f"{LINK_PREFIX}{self.segment}"


#: Prefix of the term names of :class:`LinkReference` (``link:forearm_link``).
LINK_PREFIX = "link:"


def link_references(law: ReferenceLaw, robot: Robot, q: ArrayLike, obstacles: Iterable[Obstacle],
                    link_radius: float = 0.0) -> list[LinkReference]:
    """:meth:`ReferenceLaw` at the closest point of every moving link segment (module docstring).

    Segments that no joint moves (the base) get no reference. Without obstacles every moving
    segment gets a zero reference at its midpoint ("keep still"). The speed cap is
    ``law.speed_limit(segment)`` (``point_speed_limits`` may name segments).

    Raises:
        InvalidScenario: an obstacle of the wrong dimension or a negative ``link_radius``.
        InvalidProblem: a malformed ``q``.
    """
    obstacles = tuple(obstacles)
    check_dimensions(obstacles, robot.workspace_dim, f"robot {robot.name!r}")
    radius = _number(link_radius, "link_radius")
    references = []
    for name, start, end in robot.segments(q):
        nearest = None
        for obstacle in obstacles:
            proximity = segment_proximity(start, end, obstacle, radius)
            if nearest is None or proximity.distance < nearest[1].distance:
                nearest = (obstacle, proximity)
        if nearest is None:
            point, speed, normal, obstacle_id, distance = (
                0.5 * (np.asarray(start) + np.asarray(end)), 0.0, np.zeros(robot.workspace_dim),
                "", float("inf"))
        else:
            obstacle, proximity = nearest
            point, normal = proximity.point_on_link, proximity.normal
            speed = law.speed_limit(name) * law.speed_fraction(proximity.distance)
            obstacle_id, distance = obstacle.id, float(proximity.distance)
        jacobian = robot.segment_point_jacobian(q, name, point)
        if not np.any(jacobian):
            continue
        references.append(LinkReference(name, np.array(point, dtype=np.float64), jacobian,
                                        speed * np.asarray(normal, dtype=np.float64),
                                        obstacle_id, distance))
    return references


def explicit_references(directions: Mapping[str, ArrayLike],
                        magnitudes: Mapping[str, float] | float) -> dict[str, FloatArray]:
    """``Xd_i = m_i u_i / |u_i|`` (m/s) for each point ``i`` of ``directions``.

    Args:
        directions: point name -> direction ``u_i`` (any non-zero length; normalised here).
        magnitudes: point name -> speed ``m_i >= 0`` (m/s) for exactly the points of ``directions``,
            or one speed for all of them. A zero speed gives a zero reference ("keep still"), and
            then the direction may be zero too.

    Raises:
        InvalidScenario: a point with a direction but no magnitude or the reverse, a non-finite or
            zero direction with a non-zero speed, a negative or non-finite speed.
    """
    if isinstance(magnitudes, Mapping):
        for point in magnitudes:
            if point not in directions:
                raise InvalidScenario(f"magnitudes[{point!r}]: no direction given for this point")
        speeds = dict(magnitudes)
    else:
        speeds = {point: magnitudes for point in directions}
    references = {}
    for point, direction in directions.items():
        if point not in speeds:
            raise InvalidScenario(f"directions[{point!r}]: no magnitude given for this point")
        speed = _number(speeds[point], f"magnitudes[{point!r}]")
        try:
            vector = np.array(direction, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidScenario(f"directions[{point!r}]: not a numeric vector ({exc})") from None
        if vector.ndim != 1 or vector.size < 1 or not np.isfinite(vector).all():
            raise InvalidScenario(
                f"directions[{point!r}]: expected a finite vector, got {direction!r}")
        length = float(np.linalg.norm(vector))
        if speed == 0.0:
            references[point] = np.zeros_like(vector)
        elif length == 0.0:
            raise InvalidScenario(
                f"directions[{point!r}]: zero vector with magnitude {speed!r} m/s (no direction)")
        else:
            references[point] = vector * (speed / length)
    return references
