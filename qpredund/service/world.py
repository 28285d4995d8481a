"""A world model over Zenoh: perception publishes the scene, the servers keep the newest one.

Perception (a process of its own, at its own rate) publishes one ``World`` message (obstacles with
ids, a ``stamp``, a ``seq`` and a ``frame``) on ``<prefix>/worlds/<name>/obstacles``. Every server
subscribes to ``<prefix>/worlds/*/obstacles`` and keeps, per name, the *newest* message only
(:class:`WorldStore`). A model-mode request that sets ``world = "<name>"`` is solved with that
world's obstacles (together with the request's own, ids unique across both), for its collision rows
and its server-side references; the reply names the world, its stamp and seq, and its age
(``SolveResponse.world``, ``world_stamp``, ``world_seq``, ``world_age``).

Each received message goes through these checks, in this order (``now`` is the server's wall clock
at receipt, Unix s; ``skew`` is ``[worlds] skew``, by default ``DEFAULT_SKEW_FRACTION * max_age``):

1. decodable, at most ``MAX_WORLD_BYTES``, ``name`` equal to its key's name chunk, ``stamp``
   finite and > 0: else *refused*;
2. ``stamp <= now + skew``: else *refused*, the message giving both clocks (a stamp from the
   future would hold every later world back, see 3);
3. ``(stamp, seq)`` above the newest accepted one of that name, compared as a pair (the stamp
   decides; ``seq`` only orders worlds of equal stamp): else *dropped* (a delayed or replayed
   message, or a second publisher of the name) and the held world is kept. A publisher that
   restarts with its ``seq`` reset is accepted from its first message, whose stamp is later;
4. ``stamp >= now - max_age - skew``: else *refused* as stale on arrival (the scene was older than
   ``max_age`` when it arrived, even allowing the publisher's clock ``skew`` of lag);
5. ``frame`` non-empty and, when ``[worlds] frame`` is set, equal to it; the obstacles valid (ids
   unique, :func:`world_obstacles`): else *refused*.

A refused message *replaces* the held world by its error: requests naming that world get an error
reply quoting it until a message passes every check (the last good scene is not used: the scene it
described has changed, and the robot should not move on it). A dropped one changes nothing. Both
are counted (per name and in total, :meth:`WorldStore.status`) and logged (at most one line per
name and kind per ``LOG_INTERVAL_S``, with the number left out). A sample on a key that names no
world (a wildcard or other characters in the name chunk) is refused and counted in the total.

Age and staleness. A world's age is the time since this server received it, on the server's
monotonic clock; the publisher's stamp is kept for ordering and reporting only (its lag on arrival,
``now - stamp``, is reported as ``WorldStatus.lag``). A world older than ``max_age`` (s) is
*stale*, and a request naming it is answered, as configured (``stale``):

* ``"invalid"`` (default): an error reply, ``STATUS_INVALID_REQUEST``, naming the world and its age;
* ``"rest"``: a normal reply commanding rest: ``qd = 0``, ``STATUS_SCALED`` with ``task_scale = 0``
  (the end-effector speed scaled to zero), and the message saying why.

Never a solve on a silently old scene.

Liveliness: while a server holds a usable world (accepted, not replaced by a refusal) it keeps the
token ``<prefix>/worlds/<name>/servers/<server id>``, so a client can ask which servers hold which
world (:func:`world_servers`). ``<prefix>/servers/<id>/worlds`` answers a ``WorldsInfo``: every
name with its stamp, seq, age, obstacle count and counters (``qpredund client --worlds``).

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
#: Default clock skew tolerated between a publisher and the server, as a fraction of ``max_age``.
DEFAULT_SKEW_FRACTION = 0.5
#: Most worlds one server keeps (a new name beyond it is refused and logged).
MAX_WORLDS = 64
#: Largest ``World`` message, bytes (a 1e5-point cloud is 2.4 MB).
MAX_WORLD_BYTES = 8 * 1024 * 1024
#: Encoding of ``World`` payloads.
WORLD_ENCODING = "application/protobuf;qpredund.v1.World"
#: Encoding of ``WorldsInfo`` replies.
WORLDS_INFO_ENCODING = "application/protobuf;qpredund.v1.WorldsInfo"
#: Shortest time between two log lines of one kind (dropped, refused) about one world name, s: a
#: replayed log or a second publisher at 30 Hz must not flood the log (the counters stay exact).
LOG_INTERVAL_S = 1.0


def world_key(name: str, prefix: str = DEFAULT_PREFIX) -> str:
    """``<prefix>/worlds/<name>/obstacles``: where the world ``name`` is published."""
    return f"{prefix}/worlds/{name}/obstacles"


def worlds_selector(prefix: str = DEFAULT_PREFIX) -> str:
    """The key expression a server subscribes to: every world."""
    return f"{prefix}/worlds/*/obstacles"


def world_token_key(name: str, server_id: str, prefix: str = DEFAULT_PREFIX) -> str:
    """The liveliness token of a server holding the world ``name``."""
    return f"{prefix}/worlds/{name}/servers/{server_id}"


def worlds_info_key(server_id: str, prefix: str = DEFAULT_PREFIX) -> str:
    """``<prefix>/servers/<id>/worlds``: the ``WorldsInfo`` of a server (``*``: of every one)."""
    return f"{prefix}/servers/{server_id}/worlds"


def world_name_of_key(key: str, prefix: str = DEFAULT_PREFIX) -> str | None:
    """The ``<name>`` of ``<prefix>/worlds/<name>/obstacles``, or None for another key (or a name
    chunk with wildcards or other characters than letters, digits, ``_``, ``-``, ``.``)."""
    head, tail = f"{prefix}/worlds/", "/obstacles"
    if key.startswith(head) and key.endswith(tail):
        name = key[len(head):-len(tail)]
        return name if valid_chunk(name) else None
    return None


@dataclass(frozen=True)
class WorldOptions:
    """``[worlds]`` of the server configuration.

    Attributes:
        max_age: s, > 0: a world received longer ago than this (server clock) is stale.
        stale: ``"invalid"`` (error reply) or ``"rest"`` (``qd = 0``), see the module docstring.
        frame: the frame every world must be in (the served robots' base frame); ``None``: any
            non-empty frame is accepted (and reported).
        skew: s, >= 0: the largest disagreement tolerated between a publisher's clock and this
            server's (a stamp beyond ``now + skew`` is refused, one before ``now - max_age -
            skew`` is stale on arrival); ``None``: ``DEFAULT_SKEW_FRACTION * max_age``
            (:attr:`clock_skew`).
    """

    max_age: float = DEFAULT_MAX_AGE_S
    stale: str = "invalid"
    frame: str | None = None
    skew: float | None = None

    def __post_init__(self) -> None:
        if isinstance(self.max_age, bool) or not isinstance(self.max_age, (int, float)) \
                or not math.isfinite(self.max_age) or self.max_age <= 0.0:
            raise ValueError(f"worlds.max_age: must be a number of seconds > 0, got {self.max_age!r}")
        if self.stale not in STALE_POLICIES:
            raise ValueError(f"worlds.stale: unknown policy {self.stale!r} "
                             f"(known: {', '.join(STALE_POLICIES)})")
        if self.frame is not None and (not isinstance(self.frame, str) or not self.frame):
            raise ValueError(f"worlds.frame: expected a non-empty frame name, got {self.frame!r}")
        if self.skew is not None:
            if isinstance(self.skew, bool) or not isinstance(self.skew, (int, float)) \
                    or not math.isfinite(self.skew) or self.skew < 0.0:
                raise ValueError(f"worlds.skew: must be a number of seconds >= 0, got {self.skew!r}")
            object.__setattr__(self, "skew", float(self.skew))
        object.__setattr__(self, "max_age", float(self.max_age))

    @property
    def clock_skew(self) -> float:
        """The clock skew tolerated, s: ``skew``, or ``DEFAULT_SKEW_FRACTION * max_age``."""
        return DEFAULT_SKEW_FRACTION * self.max_age if self.skew is None else self.skew

    @classmethod
    def from_table(cls, table: Any) -> WorldOptions:
        """From the parsed ``[worlds]`` TOML table (unknown keys are errors)."""
        if not isinstance(table, dict):
            raise ValueError(f"worlds: expected a table, got {type(table).__name__}")
        unknown = sorted(set(table) - {"max_age", "stale", "frame", "skew"})
        if unknown:
            raise ValueError(f"worlds.{unknown[0]}: unknown key (known: frame, max_age, skew, "
                             "stale)")
        return cls(**table)


@dataclass(frozen=True, eq=False)
class HeldWorld:
    """A validated world as a server holds it."""

    name: str
    stamp: float                      # s, Unix time (the publisher's clock)
    frame: str
    obstacles: tuple[Obstacle, ...]
    seq: int
    received: float                   # s, the server's monotonic clock at receipt
    received_wall: float              # s, the server's wall clock at receipt

    def age(self, monotonic: float) -> float:
        """s since this server received it (``monotonic``: the server's clock now)."""
        return monotonic - self.received

    @property
    def lag(self) -> float:
        """The server's wall clock minus the stamp at receipt, s (negative: stamped ahead)."""
        return self.received_wall - self.stamp


def parse_world(payload: bytes, name: str) -> pb.World:
    """Decode a ``World`` payload received on the key of world ``name``: check 1 of the module
    docstring (the size, the name, a finite stamp > 0).

    Raises:
        InvalidRequest: naming the field (``world.name``, ``world.stamp``, or ``payload``).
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
    return message


def check_future(stamp: float, now: float, options: WorldOptions) -> None:
    """Check 2: ``stamp`` (publisher, Unix s) at most ``skew`` ahead of ``now`` (server, Unix s)."""
    skew = options.clock_skew
    if stamp > now + skew:
        raise InvalidRequest(
            f"world.stamp: {stamp:.6f} is {stamp - now:.3f} s ahead of this server's clock "
            f"({now:.6f}, Unix s), more than skew {skew:g} s: synchronise the publisher's clock "
            f"(NTP/PTP) or raise [worlds] skew")


def check_arrival(stamp: float, now: float, options: WorldOptions) -> None:
    """Check 4: ``stamp`` not older than ``max_age + skew`` behind ``now`` (both Unix s)."""
    limit = options.max_age + options.clock_skew
    if now - stamp > limit:
        raise InvalidRequest(
            f"world.stamp: {stamp:.6f} is {now - stamp:.3f} s behind this server's clock "
            f"({now:.6f}, Unix s) on arrival, more than max_age {options.max_age:g} s + skew "
            f"{options.clock_skew:g} s: stale on arrival (a delayed message, or the publisher's "
            f"clock lags: synchronise it)")


def check_content(message: pb.World, options: WorldOptions) -> tuple[Obstacle, ...]:
    """Check 5: the frame and the obstacles; returns the obstacles (errors name the field)."""
    if not message.frame:
        raise InvalidRequest("world.frame: empty (name the frame the obstacles are in)")
    if options.frame is not None and message.frame != options.frame:
        raise InvalidRequest(f"world.frame: {message.frame!r}, but this server takes worlds in "
                             f"{options.frame!r} (the robots' base frame)")
    return world_obstacles(message)


def world_obstacles(message: pb.World) -> tuple[Obstacle, ...]:
    """The obstacles of a ``World`` (errors name ``world.obstacles[i]``)."""
    from ..wire import obstacles_from_proto

    try:
        return obstacles_from_proto(message.obstacles)
    except InvalidProblem as exc:
        raise InvalidRequest(f"world.{exc}") from None


@dataclass
class _Record:
    """What a store knows of one world name (mutated under the store's lock)."""

    world: HeldWorld | None = None    # the newest accepted: what ordering compares against
    refusal: str | None = None        # set when a later message was refused: the world unusable
    received: int = 0
    accepted: int = 0
    dropped: int = 0
    refused: int = 0

    @property
    def usable(self) -> bool:
        return self.world is not None and self.refusal is None


class _LogLimiter:
    """At most one line per key per ``LOG_INTERVAL_S``; a line tells how many were left out."""

    def __init__(self, monotonic: Callable[[], float]) -> None:
        self._monotonic = monotonic
        self._last: dict[tuple[str, str], float] = {}
        self._left_out: dict[tuple[str, str], int] = {}

    def warn(self, key: tuple[str, str], message: str) -> None:
        now = self._monotonic()
        last = self._last.get(key)
        if last is not None and now - last < LOG_INTERVAL_S:
            self._left_out[key] = self._left_out.get(key, 0) + 1
            return
        left_out = self._left_out.pop(key, 0)
        self._last[key] = now
        log.warning("%s%s", message, f" ({left_out} more like it since the last line)"
                    if left_out else "")


class WorldStore:
    """The newest world per name (thread-safe): written by the subscriber, read by the workers.

    ``on_held(name, held)`` is called (outside the lock) when a name becomes usable
    (``held=True``) or stops being so (``held=False``: a message was refused); the server declares
    or undeclares the liveliness token there. ``wall_clock`` (Unix s) is what stamps are checked
    against, ``monotonic`` (s) what ages are measured on.
    """

    def __init__(self, options: WorldOptions = WorldOptions(), *,
                 wall_clock: Callable[[], float] = time.time,
                 monotonic: Callable[[], float] = time.monotonic,
                 on_held: Callable[[str, bool], None] | None = None) -> None:
        self.options = options
        self._wall = wall_clock
        self._monotonic = monotonic
        self._on_held = on_held
        self._records: dict[str, _Record] = {}
        self._lock = threading.Lock()
        self._log = _LogLimiter(monotonic)
        self.received = 0
        self.accepted = 0
        self.dropped = 0
        self.refused = 0

    def receive(self, name: str, payload: bytes) -> HeldWorld | None:
        """Take one published payload for world ``name`` (checks of the module docstring); the
        world it became, or None (dropped or refused)."""
        received, now = self._monotonic(), self._wall()
        options = self.options
        with self._lock:
            record = self._records.get(name)
            if record is None:
                if len(self._records) >= MAX_WORLDS:
                    self.received += 1
                    self.refused += 1
                    self._log.warn(("", "full"), f"world {name!r} refused: {MAX_WORLDS} world "
                                   "names held already")
                    return None
                record = self._records[name] = _Record()
            record.received += 1
            self.received += 1
            newest = record.world
        try:
            message = parse_world(payload, name)
            check_future(message.stamp, now, options)
            if newest is not None and (message.stamp, message.seq) <= (newest.stamp, newest.seq):
                self._drop(record, message, newest)
                return None
            check_arrival(message.stamp, now, options)
            obstacles = check_content(message, options)
        except InvalidProblem as exc:
            self._refuse(record, name, f"world {name!r}: the latest message was refused: {exc}")
            return None
        world = HeldWorld(name=name, stamp=message.stamp, frame=message.frame, obstacles=obstacles,
                          seq=message.seq, received=received, received_wall=now)
        with self._lock:
            newest = record.world  # another thread may have accepted one meanwhile
            superseded = newest is not None and (world.stamp, world.seq) <= (newest.stamp,
                                                                              newest.seq)
            was_usable = record.usable
            if not superseded:
                record.world, record.refusal = world, None
                record.accepted += 1
                self.accepted += 1
        if superseded:
            assert newest is not None
            self._drop(record, message, newest)
            return None
        if self._on_held is not None and not was_usable:
            self._on_held(name, True)
        return world

    def refuse_key(self, key: str) -> None:
        """A sample on ``key`` that names no world (see :func:`world_name_of_key`): refused,
        counted in the total only (its name is not one a request could give)."""
        with self._lock:
            self.received += 1
            self.refused += 1
        self._log.warn(("", "key"), f"world sample on {key!r} refused: not "
                       "<prefix>/worlds/<name>/obstacles with a name of letters, digits, '_', "
                       "'-', '.'")

    def _drop(self, record: _Record, message: pb.World, newest: HeldWorld) -> None:
        with self._lock:
            record.dropped += 1
            self.dropped += 1
        self._log.warn((newest.name, "dropped"), (
            f"world {newest.name!r} dropped: stamp {message.stamp:.6f} seq {message.seq} is not "
            f"newer than the held stamp {newest.stamp:.6f} seq {newest.seq} (a delayed or "
            "replayed message, or a second publisher of the name)"))

    def _refuse(self, record: _Record, name: str, message: str) -> None:
        with self._lock:
            was_usable = record.usable
            record.refusal = message
            record.refused += 1
            self.refused += 1
        self._log.warn((name, "refused"), message)
        if self._on_held is not None and was_usable:
            self._on_held(name, False)

    def fresh(self, name: str) -> tuple[HeldWorld, float]:
        """The held world ``name`` and its age (s since received), when usable and fresh.

        Raises:
            InvalidRequest: no world of that name was accepted, or its latest message was refused.
            StaleWorld: it was received longer than ``max_age`` ago.
        """
        with self._lock:
            record = self._records.get(name)
            world, refusal = (None, None) if record is None else (record.world, record.refusal)
        if refusal is not None:
            raise InvalidRequest(refusal)
        if world is None:
            raise InvalidRequest(f"world: no World {name!r} received by this server (publish it on "
                                 f"<prefix>/worlds/{name}/obstacles)")
        age = world.age(self._monotonic())
        if age > self.options.max_age:
            raise StaleWorld(world.name, world.stamp, world.seq, age, self.options.max_age,
                             world_key(world.name, "<prefix>"))
        return world, age

    def names(self) -> list[str]:
        """Names of the usable worlds (accepted, latest message not refused), sorted."""
        with self._lock:
            return sorted(n for n, record in self._records.items() if record.usable)

    def status(self, server_id: str = "") -> pb.WorldsInfo:
        """Every name's world and counters, and the totals (``WorldsInfo``, by name)."""
        monotonic, now = self._monotonic(), self._wall()
        options = self.options
        info = pb.WorldsInfo(server_id=server_id, stamp=now, max_age=options.max_age,
                             skew=options.clock_skew)
        with self._lock:
            info.received, info.accepted = self.received, self.accepted
            info.dropped, info.refused = self.dropped, self.refused
            records = sorted(self._records.items())
            for name, record in records:
                status = info.worlds.add(name=name, received=record.received,
                                         accepted=record.accepted, dropped=record.dropped,
                                         refused=record.refused)
                world = record.world
                if world is not None:
                    status.stamp, status.seq, status.frame = world.stamp, world.seq, world.frame
                    status.age, status.lag = world.age(monotonic), world.lag
                    status.obstacles = len(world.obstacles)
                if record.refusal is not None:
                    status.error = record.refusal
                elif world is None:
                    status.error = "no world accepted"
                elif status.age > options.max_age:
                    status.error = f"stale: received {status.age:.3f} s ago > max_age " \
                                   f"{options.max_age:g} s"
                status.usable = not status.error
        return info


def stale_reply(exc: StaleWorld, policy: str, dof: int, seq: int) -> tuple[pb.SolveResponse, bool]:
    """``(reply, ok)`` to a request naming a stale world, by ``policy`` (module docstring)."""
    from ..wire import error_response

    if policy == "rest":
        response = pb.SolveResponse(status=pb.STATUS_SCALED, task_scale=0.0, seq=seq,
                                    message=f"{exc}; commanding rest", qdot=[0.0] * dof)
        ok = True
    else:
        response = error_response(exc, seq)
        ok = False
    response.world, response.world_stamp = exc.name, exc.stamp
    response.world_seq, response.world_age = exc.seq, exc.age
    return response, ok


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

