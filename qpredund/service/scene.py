"""The scene of a model-mode request on the server: its obstacles and server-side references.

A model-mode request may leave the whole algorithm to the server: it sends ``q``, the end-effector
velocity, the obstacles (``obstacles``, or ``world``: the latest ``World`` a perception process
published, :mod:`qpredund.service.world`, or both) and, instead of precomputed ``terms``,
``references.from_obstacles``: the parameters of the one reference law
(:class:`qpredund.references.ReferenceLaw`). The server then computes, at ``q`` and from its own
model of the robot, exactly what a local simulation computes (:meth:`qpredund.scenario.Scenario.
references`)::

    Xd_i = cap(sum_o v_max_i profile(u_io) n_io, v_max_i),
    u_io = clip((d_influence - d_io) / (d_influence - d_safe), 0, 1)                         (m/s)

for the control points ``references.points`` (default: every point but the end-effector and the
points that coincide with it), each term weighted by ``references.weights[point]`` (default 1).
Together with ``constraints`` the same obstacles give the collision rows.

Rules (each violation an :class:`~qpredund.errors.InvalidRequest` naming the field): ``terms`` and
``references`` are exclusive; obstacle ids are unique across the request and its world; obstacles
(given or from a world) need ``constraints`` or ``references`` (else they would be ignored).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .._generated.qpredund.v1 import controller_pb2 as pb
from ..errors import InvalidRequest, InvalidScenario
from ..geometry.obstacles import Obstacle
from ..problem import Term
from ..references import ReferenceLaw
from ..terms.law import LawReferences

if TYPE_CHECKING:
    from ..robots.base import Robot
    from .world import HeldWorld, WorldStore


@dataclass(frozen=True, eq=False)
class Scene:
    """What a model-mode request is solved against (besides its robot and ``q``)."""

    obstacles: tuple[Obstacle, ...] = ()
    world: HeldWorld | None = None
    world_age: float = 0.0            # s since the server received the world, when it was taken


def request_scene(request: pb.SolveRequest, worlds: WorldStore | None, *,
                  server_constraints: bool = False) -> Scene:
    """The request's obstacles, then those of the world it names (held, fresh).

    ``server_constraints``: the server applies its own constraints to a request without any
    (``[defaults.constraints]``), so obstacles without ``constraints`` are used.

    Raises:
        InvalidRequest: bad obstacles, an unknown or rejected world, duplicate ids, obstacles
            that nothing would use.
        StaleWorld: the named world was received longer than the server's ``max_age`` ago.
    """
    from ..wire import obstacles_from_proto

    own = obstacles_from_proto(request.obstacles) if request.obstacles else ()
    world, world_age = None, 0.0
    obstacles = own
    if request.world:
        if worlds is None:
            raise InvalidRequest(f"world: {request.world!r} named, but this server keeps no worlds")
        world, world_age = worlds.fresh(request.world)
        ids = {o.id for o in own if o.id}
        for index, obstacle in enumerate(world.obstacles):
            if obstacle.id and obstacle.id in ids:
                raise InvalidRequest(f"obstacles: id {obstacle.id!r} is also in world "
                                     f"{world.name!r} (obstacles[{index}] there)")
        obstacles = own + world.obstacles
    if (request.obstacles or request.world) and not (
            server_constraints or request.HasField("constraints")
            or request.HasField("references")):
        field_name = "world" if request.world else "obstacles"
        raise InvalidRequest(f"{field_name}: given without constraints or references (set "
                             "constraints.collision = true to keep the links from the obstacles, "
                             "or references.from_obstacles to steer the links away from them)")
    return Scene(obstacles, world, world_age)


def reject_in_raw_mode(request: pb.SolveRequest) -> None:
    """A raw-mode request carries its terms and rows itself: a world or server-side references
    there would be silently ignored, so they are errors."""
    if request.world:
        raise InvalidRequest(f"world: {request.world!r} named on the raw-mode key (model mode "
                             "only: send it to robots/<name>/solve)")
    if request.HasField("references"):
        raise InvalidRequest("references: model mode only (the server needs the robot's model; "
                             "raw mode carries its terms with their Jacobians)")


def law_from_proto(message: pb.ObstacleReferenceLaw) -> ReferenceLaw:
    """The :class:`ReferenceLaw` of ``references.from_obstacles`` (errors name its fields)."""
    try:
        return ReferenceLaw(d_influence=message.d_influence, d_safe=message.d_safe,
                            v_max=message.v_max, profile=message.profile or "linear",
                            point_speed_limits=dict(message.point_speed_limits))
    except InvalidScenario as exc:
        raise InvalidRequest(str(exc).replace("reference.", "references.from_obstacles.", 1)) \
            from None


def server_reference_term(message: pb.ReferenceRequest, robot: Robot,
                          referencable: tuple[str, ...]) -> LawReferences:
    """The term of ``references``: the law's ``Xd_i`` (m/s) at the step's ``q`` and obstacles for
    the requested points, in their order, with ``k_i`` per point (validated here, once).

    ``referencable``: the robot's points that may carry a reference (no end-effector, no alias).
    """
    if not message.HasField("from_obstacles"):
        raise InvalidRequest("references.from_obstacles: missing (the only reference source)")
    law = law_from_proto(message.from_obstacles)
    for point in dict(law.point_speed_limits):
        if point not in referencable:
            raise InvalidRequest(_unknown("references.from_obstacles.point_speed_limits", point,
                                          robot, referencable))
    points = tuple(message.points) or referencable
    seen: set[str] = set()
    for index, point in enumerate(points):
        if point not in referencable:
            raise InvalidRequest(_unknown(f"references.points[{index}]", point, robot,
                                          referencable))
        if point in seen:
            raise InvalidRequest(f"references.points[{index}]: {point!r} appears twice")
        seen.add(point)
    weights: dict[str, float] = {}
    for point, weight in message.weights.items():
        if point not in seen:
            raise InvalidRequest(f"references.weights[{point!r}]: not one of the referenced points "
                                 f"({', '.join(points)})")
        if not math.isfinite(weight) or weight < 0.0:
            raise InvalidRequest(f"references.weights[{point!r}]: must be finite and >= 0, "
                                 f"got {weight!r}")
        weights[point] = float(weight)
    return LawReferences(law, points, {point: weights.get(point, 1.0) for point in points})


def _unknown(field_name: str, point: str, robot: Robot, referencable: tuple[str, ...]) -> str:
    if point in robot.control_points:
        return (f"{field_name}: {point!r} is the end-effector, whose velocity is the constraint "
                "(give it as ee_velocity)")
    return (f"{field_name}: unknown control point {point!r} of robot {robot.name!r} "
            f"(known: {', '.join(referencable)})")


def describe_scene(response: pb.SolveResponse, scene: Scene | None, terms: Sequence[Term],
                   server_side: bool) -> None:
    """Write the world used and (for server-side references) the terms used into ``response``."""
    if scene is not None and scene.world is not None:
        response.world = scene.world.name
        response.world_stamp = scene.world.stamp
        response.world_seq = scene.world.seq
        response.world_age = scene.world_age
    if server_side:
        for term in terms:
            response.references.add(point=term.point, velocity=term.velocity.tolist(),
                                    weight=term.weight)
