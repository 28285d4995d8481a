"""A world model over Zenoh: perception publishes the scene, the servers keep the latest one.

Perception (a process of its own, at its own rate) publishes one ``World`` message (obstacles with
ids, a ``stamp`` and a ``frame``) on ``<prefix>/worlds/<name>/obstacles``. Every server subscribes
to ``<prefix>/worlds/*/obstacles`` and keeps, per name, the *latest* message only
(:class:`WorldStore`). A model-mode request that sets ``world = "<name>"`` is solved with that
world's obstacles (together with the request's own, ids unique across both), for its collision rows
and its server-side references; the reply names the world and its stamp (``SolveResponse.world``,
``world_stamp``).

Age and staleness. A world's age is ``max(now - stamp, time since it was received)``: the first
needs the publisher's and the server's clocks to agree (NTP/PTP, as on any robot), the second holds
on the server's own clock alone, so the age is never under-estimated (a publisher clock running
ahead cannot make a scene look fresh). A world older than ``max_age`` (s) is *stale*, and a request
naming it is answered, as configured (``stale``):

* ``"invalid"`` (default): an error reply, ``STATUS_INVALID_REQUEST``, naming the world and its age;
* ``"rest"``: a normal reply commanding rest: ``qd = 0``, ``STATUS_SCALED`` with ``task_scale = 0``
  (the end-effector speed scaled to zero), and the message saying why.

Never a solve on a silently old scene. A message that fails validation (bad obstacles, a name that
does not match its key, a missing stamp, a frame other than the configured one) *replaces* the held
world by its error: requests naming that world get an error reply quoting it until a valid message
arrives (the last good scene is not used: the scene it described has changed).

Liveliness: while a server holds a valid world it keeps the token
``<prefix>/worlds/<name>/servers/<server id>``, so a client can ask which servers hold which world
(:func:`world_servers`).

The publisher side: :func:`world_message` builds the message from :mod:`qpredund.geometry`
obstacles (or ``Obstacle`` messages) and :class:`WorldPublisher` puts it on the key;
``Client.world_publisher(name)`` gives one on a client's session.
"""

from __future__ import annotations

import itertools
import logging
import math
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from .._generated.qpredund.v1 import controller_pb2 as pb
from ..errors import InvalidProblem, InvalidRequest, StaleWorld
from ..geometry.obstacles import Obstacle
from .keys import DEFAULT_PREFIX, valid_chunk

log = logging.getLogger("qpredund.service")

#: What a server does with a request naming a stale world.
STALE_POLICIES = ("invalid", "rest")
#: Default largest age of a usable world, s (perception runs at 10-30 Hz; a few frames may drop).
DEFAULT_MAX_AGE_S = 0.5
#: Most worlds one server keeps (a new name beyond it is refused and logged).
MAX_WORLDS = 64
#: Largest ``World`` message, bytes (a 1e5-point cloud is 2.4 MB).
MAX_WORLD_BYTES = 8 * 1024 * 1024
#: Encoding of ``World`` payloads.
WORLD_ENCODING = "application/protobuf;qpredund.v1.World"


def world_key(name: str, prefix: str = DEFAULT_PREFIX) -> str:
    """``<prefix>/worlds/<name>/obstacles``: where the world ``name`` is published."""
    return f"{prefix}/worlds/{name}/obstacles"


def worlds_selector(prefix: str = DEFAULT_PREFIX) -> str:
    """The key expression a server subscribes to: every world."""
    return f"{prefix}/worlds/*/obstacles"


def world_token_key(name: str, server_id: str, prefix: str = DEFAULT_PREFIX) -> str:
    """The liveliness token of a server holding the world ``name``."""
    return f"{prefix}/worlds/{name}/servers/{server_id}"


def world_name_of_key(key: str, prefix: str = DEFAULT_PREFIX) -> str | None:
    """The ``<name>`` of ``<prefix>/worlds/<name>/obstacles``, or None for another key."""
    head, tail = f"{prefix}/worlds/", "/obstacles"
    if key.startswith(head) and key.endswith(tail):
        name = key[len(head):-len(tail)]
        return name if valid_chunk(name) else None
    return None


@dataclass(frozen=True)
class WorldOptions:
    """``[worlds]`` of the server configuration.

    Attributes:
        max_age: s, > 0: a world older than this is stale.
        stale: ``"invalid"`` (error reply) or ``"rest"`` (``qd = 0``), see the module docstring.
        frame: the frame every world must be in (the served robots' base frame); ``None``: any
            non-empty frame is accepted (and reported).
    """

    max_age: float = DEFAULT_MAX_AGE_S
    stale: str = "invalid"
    frame: str | None = None

    def __post_init__(self) -> None:
        if isinstance(self.max_age, bool) or not isinstance(self.max_age, (int, float)) \
                or not math.isfinite(self.max_age) or self.max_age <= 0.0:
            raise ValueError(f"worlds.max_age: must be a number of seconds > 0, got {self.max_age!r}")
        if self.stale not in STALE_POLICIES:
            raise ValueError(f"worlds.stale: unknown policy {self.stale!r} "
                             f"(known: {', '.join(STALE_POLICIES)})")
        if self.frame is not None and (not isinstance(self.frame, str) or not self.frame):
            raise ValueError(f"worlds.frame: expected a non-empty frame name, got {self.frame!r}")
        object.__setattr__(self, "max_age", float(self.max_age))

    @classmethod
    def from_table(cls, table: Any) -> WorldOptions:
        """From the parsed ``[worlds]`` TOML table (unknown keys are errors)."""
        if not isinstance(table, dict):
            raise ValueError(f"worlds: expected a table, got {type(table).__name__}")
        unknown = sorted(set(table) - {"max_age", "stale", "frame"})
        if unknown:
            raise ValueError(f"worlds.{unknown[0]}: unknown key (known: frame, max_age, stale)")
        return cls(**table)


@dataclass(frozen=True, eq=False)
class HeldWorld:
    """A validated world as a server holds it."""

    name: str
    stamp: float                      # s, Unix time (the publisher's)
    frame: str
    obstacles: tuple[Obstacle, ...]
    seq: int
    received: float                   # s, the server's monotonic clock at receipt
    received_wall: float              # s, the server's wall clock at receipt

    def age(self, wall: float, monotonic: float) -> float:
        """``max(wall - stamp, monotonic - received)``, s (see the module docstring)."""
        return max(wall - self.stamp, monotonic - self.received)


def parse_world(payload: bytes, name: str, options: WorldOptions) -> pb.World:
    """Decode and check a ``World`` payload received on the key of world ``name``.

    Raises:
        InvalidRequest: naming the field (``world.name``, ``world.stamp``, ``world.frame``, or
            ``payload``); obstacles are checked by :func:`world_obstacles`.
    """
    if len(payload) > MAX_WORLD_BYTES:
        raise InvalidRequest(f"payload: {len(payload)} bytes exceed the limit of {MAX_WORLD_BYTES}")
    message = pb.World()
    try:
        message.ParseFromString(payload)
    except Exception as exc:  # noqa: BLE001 - DecodeError and friends
        raise InvalidRequest(f"payload: not a qpredund.v1.World ({exc})") from None
    if message.name != name:
        raise InvalidRequest(f"world.name: {message.name!r} published on the key of world {name!r}")
    if not math.isfinite(message.stamp) or message.stamp <= 0.0:
        raise InvalidRequest(f"world.stamp: must be the Unix time of the scene (s, > 0), "
                             f"got {message.stamp!r}")
    if not message.frame:
        raise InvalidRequest("world.frame: empty (name the frame the obstacles are in)")
    if options.frame is not None and message.frame != options.frame:
        raise InvalidRequest(f"world.frame: {message.frame!r}, but this server takes worlds in "
                             f"{options.frame!r} (the robots' base frame)")
    return message


def world_obstacles(message: pb.World) -> tuple[Obstacle, ...]:
    """The obstacles of a ``World`` (errors name ``world.obstacles[i]``)."""
    from ..wire import obstacles_from_proto

    try:
        return obstacles_from_proto(message.obstacles)
    except InvalidProblem as exc:
        raise InvalidRequest(f"world.{exc}") from None


class WorldStore:
    """The latest world per name (thread-safe): written by the subscriber, read by the workers.

    ``on_held(name, held)`` is called (outside the lock) when a name goes from not held to held
    (``held=True``) or back (``held=False``: its latest message was rejected); the server declares or
    undeclares the liveliness token there.
    """

    def __init__(self, options: WorldOptions = WorldOptions(), *,
                 wall_clock: Callable[[], float] = time.time,
                 monotonic: Callable[[], float] = time.monotonic,
                 on_held: Callable[[str, bool], None] | None = None) -> None:
        self.options = options
        self._wall = wall_clock
        self._monotonic = monotonic
        self._on_held = on_held
        self._worlds: dict[str, HeldWorld | str] = {}   # name -> world, or the rejection message
        self._lock = threading.Lock()
        self.received = 0
        self.rejected = 0

    def receive(self, name: str, payload: bytes) -> HeldWorld | None:
        """Take one published payload for world ``name``; the held world, or None (rejected)."""
        try:
            message = parse_world(payload, name, self.options)
            world: HeldWorld | str = HeldWorld(
                name=name, stamp=message.stamp, frame=message.frame,
                obstacles=world_obstacles(message), seq=message.seq,
                received=self._monotonic(), received_wall=self._wall())
        except InvalidProblem as exc:
            world = f"world {name!r}: the latest message was rejected: {exc}"
        with self._lock:
            if name not in self._worlds and len(self._worlds) >= MAX_WORLDS:
                self.rejected += 1
                log.warning("world %r refused: %d worlds held already", name, MAX_WORLDS)
                return None
            was_held = isinstance(self._worlds.get(name), HeldWorld)
            self._worlds[name] = world
            self.received += 1
            if isinstance(world, str):
                self.rejected += 1
        if isinstance(world, str):
            log.warning("%s", world)
        is_held = isinstance(world, HeldWorld)
        if self._on_held is not None and was_held != is_held:
            self._on_held(name, is_held)
        return world if isinstance(world, HeldWorld) else None

    def get(self, name: str) -> HeldWorld:
        """The held world ``name``, fresh.

        Raises:
            InvalidRequest: no world of that name was received, or its latest message was rejected.
            StaleWorld: it is older than ``max_age``.
        """
        with self._lock:
            world = self._worlds.get(name)
        if world is None:
            raise InvalidRequest(f"world: no World {name!r} received by this server (publish it on "
                                 f"<prefix>/worlds/{name}/obstacles)")
        if isinstance(world, str):
            raise InvalidRequest(world)
        age = world.age(self._wall(), self._monotonic())
        if age > self.options.max_age:
            raise StaleWorld(world.name, world.stamp, age, self.options.max_age,
                             world_key(world.name, "<prefix>"))
        return world

    def names(self) -> list[str]:
        """Names of the worlds held (valid latest message), sorted."""
        with self._lock:
            return sorted(n for n, w in self._worlds.items() if isinstance(w, HeldWorld))


def stale_reply(exc: StaleWorld, policy: str, dof: int, seq: int) -> tuple[pb.SolveResponse, bool]:
    """``(reply, ok)`` to a request naming a stale world, by ``policy`` (module docstring)."""
    from ..wire import error_response

    if policy == "rest":
        response = pb.SolveResponse(status=pb.STATUS_SCALED, task_scale=0.0, seq=seq,
                                    message=f"{exc}; commanding rest", qdot=[0.0] * dof,
                                    world=exc.name, world_stamp=exc.stamp)
        return response, True
    response = error_response(exc, seq)
    response.world, response.world_stamp = exc.name, exc.stamp
    return response, False


# -- the publisher side ---------------------------------------------------------------------------


def world_message(name: str, obstacles: Iterable[Obstacle | pb.Obstacle], *, frame: str = "base",
                  stamp: float | None = None, seq: int = 0) -> pb.World:
    """A ``World`` named ``name`` in ``frame`` with ``obstacles`` (stamp: now, Unix time, s)."""
    from ..wire import obstacle_to_proto

    if not valid_chunk(name):
        raise InvalidRequest(f"world.name: {name!r} is not one key chunk (letters, digits, '_', "
                             "'-', '.')")
    message = pb.World(name=name, frame=frame, seq=seq,
                       stamp=time.time() if stamp is None else float(stamp))
    for obstacle in obstacles:
        message.obstacles.append(obstacle if isinstance(obstacle, pb.Obstacle)
                                 else obstacle_to_proto(obstacle))
    return message


class WorldPublisher:
    """Publishes the world ``name`` on a Zenoh session (declared once; ``seq`` counts up).

    ::

        with Client(connect=[...]) as client:
            publisher = client.world_publisher("canopy", frame="base")
            publisher.publish([Sphere([0.5, 0.1, 0.4], 0.04, id="leaf", flexible=True,
                                      max_impact_speed=0.05)])
    """

    def __init__(self, session: Any, name: str, *, frame: str = "base",
                 prefix: str = DEFAULT_PREFIX) -> None:
        import zenoh

        world_message(name, (), frame=frame, stamp=1.0)   # validates the name
        self.name = name
        self.frame = frame
        self.key = world_key(name, prefix)
        self._publisher = session.declare_publisher(
            self.key, encoding=zenoh.Encoding(WORLD_ENCODING),
            congestion_control=zenoh.CongestionControl.BLOCK, reliability=zenoh.Reliability.RELIABLE)
        self._seq = itertools.count(1)

    def publish(self, obstacles: Iterable[Obstacle | pb.Obstacle], *,
                stamp: float | None = None) -> pb.World:
        """Publish the scene (stamp: now); returns the message sent."""
        message = world_message(self.name, obstacles, frame=self.frame, stamp=stamp,
                                seq=next(self._seq))
        self._publisher.put(message.SerializeToString())
        return message

    def close(self) -> None:
        try:
            self._publisher.undeclare()
        except Exception:  # noqa: BLE001 - already closed with its session
            pass


def world_servers(session: Any, name: str, prefix: str = DEFAULT_PREFIX,
                  timeout: float = 2.0) -> list[str]:
    """Ids of the servers that hold the world ``name`` now (their liveliness tokens)."""
    head = world_token_key(name, "", prefix)
    replies = session.liveliness().get(world_token_key(name, "*", prefix), timeout=timeout)
    return sorted(str(reply.ok.key_expr)[len(head):] for reply in replies if reply.ok is not None)

