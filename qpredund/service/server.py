"""The Zenoh server: queryables, worker threads, the liveliness token, clean shutdown.

Threads:

* Zenoh's own threads (Rust) receive queries and send replies; zenoh-python runs each queryable's
  Python callback on a thread of its own, fed by a channel, one query at a time.
* A solve queryable's thread solves a cheap request itself, with Controllers of its own, and
  replies (:mod:`.routing`: the expected handler time of the request's key and size class is at
  most ``INLINE_BUDGET_S``). An expensive one (or one whose ``client_id`` session another thread
  is solving in) it puts on one shared queue (a bounded number may wait: beyond ``max_pending``
  a query is refused at once with a "server busy" error reply).
* ``workers`` threads take queries from that queue, each with its own Controllers, so one slow
  request holds one worker and neither another worker nor the queryable threads: a fast client
  on the same key keeps being answered while it runs.
* ``info`` replies and the answers about unknown robots are constant-time and sent from the
  callback itself.

While serving, the interpreter's switch interval is ``SWITCH_INTERVAL_S`` (restored on close),
so that a queryable thread waiting for the GIL behind a worker gets it within a fraction of a
millisecond.

Queryables (``complete=True``, so that with several replicas on a key one of them answers):

* ``<prefix>/solve`` (raw mode) and ``<prefix>/robots/<name>/solve`` (model mode) per robot;
* ``<prefix>/robots/<name>/info`` per robot;
* a subscriber on ``<prefix>/worlds/*/obstacles``: the newest ``World`` per name
  (:mod:`qpredund.service.world`), with a liveliness token ``<prefix>/worlds/<name>/servers/<id>``
  while it is held, and ``<prefix>/servers/<id>/worlds`` (not complete: one per server, a query on
  ``servers/*/worlds`` hears each): a ``WorldsInfo`` of what this server holds and its counters;
* ``<prefix>/robots/**`` (not complete): answers a key of a robot this server does not serve with
  an error reply naming the served robots. Zenoh routes a query to a complete queryable when one
  matches, so on a network where another replica serves the robot, that replica answers; a client
  that gets both an error and a normal reply keeps the normal one (:mod:`qpredund.client` does).

Every query is finalised (``with query:``), so a client never waits for its timeout after a reply.

``Server(config, trace=StageTrace(path))`` (``qpredund serve --trace-stages FILE``) stamps every
solve query through these threads (:mod:`.trace`: arrival, handler, reply, final); off, the path
tests ``is None`` only.

Stopping (:meth:`Server.close`, on SIGTERM/SIGINT) hands the service over to the other replicas
before the session ends, without a query left unanswered:

1. withdraw the liveliness tokens (``<prefix>/servers/<id>``: this replica is leaving; and its
   worlds');
2. for each complete queryable declare an incomplete twin on the same key with the same callback,
   undeclare the complete one, then declare a second, silent incomplete twin. Every Zenoh node
   recomputes its query routes of a key when a queryable is *declared* on it, so after step 2 each
   node routes the key to a remaining complete queryable (another replica) when there is one, and
   to this replica's answering twin when there is none;
3. drain: keep answering until no query arrived for ``DRAIN_QUIET_S`` and the queue is empty
   (at most ``DRAIN_MAX_S``);
4. refuse what still arrives with an error reply ("server stopping"), let the workers finish the
   queue, and close the session *without undeclaring*: the other nodes then remove this replica's
   queryables with its connection, which also recomputes their routes.

Why not undeclare and close, as Zenoh's examples do: with eclipse-zenoh 1.10.2 a peer (and a
router's client and peer faces) does not recompute its routes when one of two complete queryables
on a key is undeclared (the merged queryable information is unchanged), so it keeps sending the
key's queries to the undeclared one, and, once that replica's session is closed, into a closed
connection: no reply until the client's timeout, for every query, until some other declaration on
the key (eclipse-zenoh/zenoh#2660 fixed this for routers only; the peer and broker hats still
return ``Noop``). docs/restarts.md has the measurements.
"""

from __future__ import annotations

import logging
import queue
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .._generated.qpredund.v1 import controller_pb2 as pb
from ..errors import InvalidRequest
from ..robots.observability import describe_unseen
from ..wire import error_response
from .config import ServeConfig, default_server_id, server_zenoh_config
from .handlers import PoolCache, RequestHandler, ServedRobot, SessionBusy, forward_kinematics
from .keys import (
    FK_ENCODING,
    INFO_ENCODING,
    RESPONSE_ENCODING,
    robot_fk_key,
    robot_info_key,
    robot_solve_key,
    robots_root,
    server_token_key,
    solve_key,
)
from .publish import PublishOptions, StatePublisher
from .routing import SWITCH_INTERVAL_S, CostModel
from .trace import StageTrace
from .world import (
    WORLDS_INFO_ENCODING,
    WorldStore,
    world_name_of_key,
    world_token_key,
    worlds_info_key,
    worlds_selector,
)

if TYPE_CHECKING:
    import zenoh

log = logging.getLogger("qpredund.service")

#: The error reply to a solve query that reaches a replica after its drain.
STOPPING_MESSAGE = "server stopping: retry (another replica serves the key, if one is up)"

#: Longest wait for the workers to finish their current solve at shutdown, s.
JOIN_TIMEOUT_S = 10.0
#: The drain ends once no query arrived for this long (queries already on the wire when the
#: other nodes rerouted have arrived by then; loopback and LAN latencies are far below), s.
DRAIN_QUIET_S = 0.2
#: ... or after this long in any case (clients that can only reach this replica, e.g. client-mode
#: sessions attached to it, keep sending to it until its session closes), s.
DRAIN_MAX_S = 3.0


@dataclass
class ServerStats:
    """Counters, for the stop line and for tests (not thread-exact; good enough for reporting)."""

    solved: int = 0
    invalid: int = 0
    refused: int = 0
    internal_errors: int = 0
    started_at: float = field(default_factory=time.monotonic)


class Server:
    """``qpredund serve``: :meth:`start`, then :meth:`wait` for a stop request, then :meth:`close`.

    Usable as a context manager (``with Server(config) as server: ...``), which starts and closes.
    """

    def __init__(self, config: ServeConfig, publish: PublishOptions | None = None,
                 trace: StageTrace | None = None) -> None:
        self.config = config
        self.publish = publish          # --publish-state: StepState per solved step (publish.py)
        self.trace = trace              # --trace-stages: per-query timestamps (trace.py)
        self.publisher: StatePublisher | None = None
        self.robots = {entry.name: ServedRobot.load(entry) for entry in config.robots}
        for served in self.robots.values():
            if served.unseen_joints:
                log.warning("robot %r: %s", served.name, describe_unseen(served.unseen_joints))
        self.worlds = WorldStore(config.worlds, on_held=self._world_held)
        self.handler = RequestHandler(self.robots, config.defaults, config.max_sessions,
                                      self.worlds)
        self._world_tokens: dict[str, zenoh.LivelinessToken] = {}
        self._world_lock = threading.Lock()
        self.stats = ServerStats()
        self.server_id: str | None = None
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self.costs = CostModel(budget_s=config.inline_budget_ms * 1e-3)
        self._switch_interval: float | None = None
        self._workers: list[threading.Thread] = []
        self._declared: list = []                      # referenced until the session closes
        self._complete: list = []                      # the complete queryables, until hand-over
        self._complete_specs: list[tuple[str, Callable]] = []
        self._token: zenoh.LivelinessToken | None = None
        self._refusing = False
        self._last_query_at = time.monotonic()
        self._session: zenoh.Session | None = None
        self._stop = threading.Event()
        self._closed = False

    # -- life cycle ----------------------------------------------------------------------------

    def start(self) -> Server:
        import zenoh

        config = self.config
        self._response_encoding = zenoh.Encoding(RESPONSE_ENCODING)
        self._info_encoding = zenoh.Encoding(INFO_ENCODING)
        zconfig = server_zenoh_config(config)
        session = self._session = zenoh.open(zconfig)
        self.server_id = config.server_id or default_server_id()
        if self.publish is not None:
            self.publisher = StatePublisher(session, config.prefix, self.publish).start()
        log.info("started id=%s zid=%s mode=%s listen=%s connect=%s prefix=%s robots=%s "
                 "workers=%d inline_budget_ms=%g", self.server_id, session.zid(),
                 _json_or(zconfig, "mode", "peer"),
                 ",".join(_endpoints(zconfig, "listen")) or "-",
                 ",".join(_endpoints(zconfig, "connect")) or "-", config.prefix,
                 ",".join(self.robots), config.workers, config.inline_budget_ms)
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        for index in range(config.workers):
            pools = PoolCache()
            self.handler.warm_up(pools)
            thread = threading.Thread(target=self._work, args=(pools,),
                                      name=f"qpredund-worker-{index}", daemon=True)
            thread.start()
            self._workers.append(thread)
        prefix = config.prefix
        specs = [(solve_key(prefix), self._tracked(self._enqueuer(solve_key(prefix), None)))]
        for name, served in self.robots.items():
            key = robot_solve_key(name, prefix)
            specs.append((key, self._tracked(self._enqueuer(key, served))))
            info_key = robot_info_key(name, prefix)
            specs.append((info_key, self._tracked(
                self._info_replier(info_key, served.info().SerializeToString()), refuse=False)))
            fk_key = robot_fk_key(name, prefix)
            specs.append((fk_key, self._tracked(self._fk_replier(fk_key, served), refuse=False)))
        for key, callback in specs:
            self._complete.append(session.declare_queryable(key, callback, complete=True))
            self._complete_specs.append((key, callback))
        self._declared.append(session.declare_queryable(
            f"{robots_root(prefix)}/**", self._unknown_robot, complete=False))
        self._declared.append(session.declare_subscriber(worlds_selector(prefix),
                                                         self._on_world))
        self._declared.append(session.declare_queryable(
            worlds_info_key(self.server_id, prefix), self._worlds_replier(), complete=False))
        self._token = session.liveliness().declare_token(server_token_key(self.server_id, prefix))
        log.info("ready: %s, %s/robots/{%s}/{solve,info,fk}, token %s", solve_key(prefix),
                 prefix, ",".join(self.robots), server_token_key(self.server_id, prefix))
        return self

    def request_stop(self) -> None:
        """Ask :meth:`wait` to return (safe from a signal handler)."""
        self._stop.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until :meth:`request_stop`; True when stopped (False when ``timeout`` passed)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._stop.is_set():
            remaining = 0.5 if deadline is None else min(0.5, deadline - time.monotonic())
            if remaining <= 0:
                return False
            self._stop.wait(remaining)  # short waits keep the main thread responsive to signals
        return True

    def close(self, reason: str = "stopped") -> None:
        """Hand the keys over to the other replicas, drain, close (see the module docstring)."""
        if self._closed:
            return
        self._closed = True
        began = time.monotonic()
        with self._world_lock:  # liveliness only: withdrawn at once, like the server's token
            for world_token in self._world_tokens.values():
                _quietly(world_token.undeclare)
            self._world_tokens.clear()
        if self._session is not None and self._token is not None:
            _quietly(self._token.undeclare)
            self._hand_over()
            drained = self._drain()
            log.info("stopping (%s): token withdrawn, queries handed over, drained in %.2f s%s",
                     reason, time.monotonic() - began, "" if drained else
                     f" (queries still arriving after {DRAIN_MAX_S:g} s: the rest are refused)")
        self._refusing = True
        for _ in self._workers:
            self._queue.put(None)
        deadline = time.monotonic() + JOIN_TIMEOUT_S
        for thread in self._workers:
            thread.join(max(0.0, deadline - time.monotonic()))
        self._refuse_queued()
        if self.publisher is not None:
            self.publisher.close()
        if self.trace is not None:
            _quietly(self.trace.write)
        if self._session is not None:
            # Not undeclared first: see the module docstring (the other nodes drop this
            # replica's queryables with its connection, and recompute their routes).
            _quietly(self._session.close)
        if self._switch_interval is not None:
            sys.setswitchinterval(self._switch_interval)
        stats, worlds = self.stats, self.worlds
        log.info("stopped (%s): %d solved, %d invalid, %d refused, %d internal errors, up %.1f s; "
                 "worlds: %d received, %d accepted, %d dropped, %d refused", reason, stats.solved,
                 stats.invalid, stats.refused, stats.internal_errors,
                 time.monotonic() - stats.started_at, worlds.received, worlds.accepted,
                 worlds.dropped, worlds.refused)

    def _hand_over(self) -> None:
        """Step 2 of the module docstring: every node reroutes this replica's keys."""
        session = self._session
        assert session is not None  # start() opened it
        for key, callback in self._complete_specs:  # answers while the routes still lead here
            self._declared.append(session.declare_queryable(key, callback, complete=False))
        for queryable in self._complete:
            _quietly(queryable.undeclare)
        self._complete.clear()
        for key, _callback in self._complete_specs:  # a declaration on the key: nodes reroute
            self._declared.append(session.declare_queryable(key, _finalise, complete=False))

    def _drain(self) -> bool:
        """Step 3: wait for quiet (True) or ``DRAIN_MAX_S`` (False)."""
        self._last_query_at = time.monotonic()
        deadline = self._last_query_at + DRAIN_MAX_S
        while True:
            now = time.monotonic()
            if now - self._last_query_at >= DRAIN_QUIET_S and self._queue.qsize() == 0:
                return True
            if now >= deadline:
                return False
            time.sleep(0.01)

    def _refuse_queued(self) -> None:
        """Queries enqueued after the workers' stop marks (a callback racing the stop)."""
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                return
            if item is not None:
                self._refuse(item[3], STOPPING_MESSAGE)  # (key_expr, key, served, query, ...)

    def __enter__(self) -> Server:
        return self.start()

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- callbacks (each queryable's thread: solve what is cheap, hand over the rest) -------

    def _tracked(self, callback: Callable, refuse: bool = True) -> Callable:
        """``callback`` behind the life cycle: notes the arrival (for the drain) and, once the
        server stops taking queries, refuses solve queries with an error reply."""
        def on_query(query) -> None:
            self._last_query_at = time.monotonic()
            if refuse and self._refusing:
                self._refuse(query, STOPPING_MESSAGE)
            else:
                callback(query)
        return on_query

    def _enqueuer(self, key: str, served: ServedRobot | None) -> Callable:
        """The solve callback of ``key``: cheap requests answered here, the rest queued."""
        put, size, limit = self._queue.put, self._queue.qsize, self.config.max_pending
        import zenoh

        key_expr = zenoh.KeyExpr(key)  # parsed once, not per reply
        inline, answer = self.costs.inline, self._answer
        clock = time.perf_counter_ns
        pools = PoolCache()  # this queryable thread's own Controllers
        self.handler.warm_up(pools)

        def serve(query) -> None:
            arrived = clock()
            payload = query.payload
            data = b"" if payload is None else payload.to_bytes()
            if inline(key, len(data)) and answer(key_expr, key, served, query, data, pools,
                                                 block=False, arrived=arrived):
                return
            if size() >= limit:
                self._refuse(query, f"server busy: {limit} requests queued; retry later")
            else:
                put((key_expr, key, served, query, data, arrived))
        return serve

    def _refuse(self, query, message: str) -> None:
        self.stats.refused += 1
        # not through error_response: no exception and no fault of the request (busy, stopping),
        # the same request may be sent again
        response = pb.SolveResponse(status=pb.STATUS_SOLVER_FAILED, message=message,
                                    server_id=self.server_id)
        try:
            with query:
                query.reply_err(response.SerializeToString(), encoding=self._response_encoding)
        except Exception as exc:  # noqa: BLE001 - a dead querier must not hurt the callback
            log.debug("refusing a query failed: %s", exc)

    def _info_replier(self, key: str, body: bytes) -> Callable:
        encoding = self._info_encoding

        def reply(query) -> None:
            try:
                with query:
                    query.reply(key, body, encoding=encoding)
            except Exception as exc:  # noqa: BLE001
                log.debug("info reply failed: %s", exc)
        return reply

    def _fk_replier(self, key: str, served: ServedRobot) -> Callable:
        """Forward kinematics in the callback: a few tens of µs, not worth a worker hand-over."""
        import zenoh

        encoding = zenoh.Encoding(FK_ENCODING)
        error_encoding = self._response_encoding

        def reply(query) -> None:
            try:
                with query:
                    payload = query.payload
                    ok, body = forward_kinematics(b"" if payload is None else payload.to_bytes(),
                                                  served)
                    if ok:
                        query.reply(key, body, encoding=encoding)
                    else:  # a SolveResponse naming the field, and this server (as every reply)
                        response = pb.SolveResponse.FromString(body)
                        response.server_id = self.server_id or ""
                        query.reply_err(response.SerializeToString(), encoding=error_encoding)
            except Exception as exc:  # noqa: BLE001
                log.debug("fk reply failed: %s", exc)
        return reply

    def _unknown_robot(self, query) -> None:
        try:
            with query:
                key = str(query.key_expr)
                if any(c in key for c in "*$"):
                    return  # a wildcard query (e.g. robots/*/info): the robots' own queryables answer
                rest = key[len(robots_root(self.config.prefix)) + 1:].split("/")
                if len(rest) == 2 and rest[0] in self.robots and rest[1] in ("solve", "info", "fk"):
                    return  # served here: its own queryable answers
                if rest[0] in self.robots:
                    message = (f"key: {key!r} is not a service key (expected "
                               f"{robot_solve_key(rest[0], self.config.prefix)}, .../info or .../fk)")
                else:
                    message = (f"robot: unknown robot {rest[0]!r} (this server serves "
                               f"{', '.join(self.robots)})")
                response = error_response(InvalidRequest(message))
                response.server_id = self.server_id or ""
                query.reply_err(response.SerializeToString(), encoding=self._response_encoding)
        except Exception as exc:  # noqa: BLE001
            log.debug("unknown-robot reply failed: %s", exc)

    def _on_world(self, sample) -> None:
        """A ``World`` published on ``<prefix>/worlds/<name>/obstacles``: keep it (parsed here,
        once, not per request)."""
        try:
            key = str(sample.key_expr)
            name = world_name_of_key(key, self.config.prefix)
            if name is None:  # e.g. a put on worlds/*/obstacles: no request can name it
                self.worlds.refuse_key(key)
            else:
                payload = sample.payload
                self.worlds.receive(name, b"" if payload is None else payload.to_bytes())
        except Exception as exc:  # noqa: BLE001 - a bad sample must not hurt the subscriber
            log.warning("world sample on %s failed: %s", sample.key_expr, exc)

    def _worlds_replier(self) -> Callable:
        """``<prefix>/servers/<id>/worlds``: this server's ``WorldsInfo``, built per query."""
        import zenoh

        encoding = zenoh.Encoding(WORLDS_INFO_ENCODING)
        key = worlds_info_key(self.server_id or "", self.config.prefix)

        def reply(query) -> None:
            try:
                with query:
                    query.reply(key, self.worlds.status(self.server_id or "").SerializeToString(),
                                encoding=encoding)
            except Exception as exc:  # noqa: BLE001
                log.debug("worlds reply failed: %s", exc)
        return reply

    def _world_held(self, name: str, held: bool) -> None:
        """Declare (``held``) or undeclare the world's liveliness token."""
        with self._world_lock:
            if self._closed or self._session is None or self.server_id is None:
                return
            token = self._world_tokens.pop(name, None)
            if token is not None:
                _quietly(token.undeclare)
            if held:
                self._world_tokens[name] = self._session.liveliness().declare_token(
                    world_token_key(name, self.server_id, self.config.prefix))

    # -- workers ------------------------------------------------------------------------------

    def _work(self, pools: PoolCache) -> None:
        get, answer = self._queue.get, self._answer
        while True:
            item = get()
            if item is None:
                return
            key_expr, key, served, query, data, arrived = item
            answer(key_expr, key, served, query, data, pools, block=True, arrived=arrived)

    def _answer(self, key_expr, key: str, served: ServedRobot | None, query, data: bytes,
                pools: PoolCache, *, block: bool, arrived: int = 0) -> bool:
        """Solve ``data`` and reply to ``query``; False (nothing sent) when ``block`` is False
        and the request's session is in use on another thread. ``arrived``: the callback's
        ``perf_counter_ns`` (for the stage trace)."""
        stats, trace = self.stats, self.trace
        handler_start = time.perf_counter_ns() if trace is not None else 0
        started = time.thread_time_ns()  # this thread's CPU time: waits for the GIL do not count
        try:
            response, ok = self.handler.solve(data, served, pools, block=block)
        except SessionBusy:
            return False
        except Exception as exc:
            stats.internal_errors += 1
            log.error("internal error on %s: %s: %s", key, type(exc).__name__, exc,
                      exc_info=log.isEnabledFor(logging.DEBUG))
            response, ok = error_response(exc), False
        cpu_ns = time.thread_time_ns() - started
        handler_end = time.perf_counter_ns() if trace is not None else 0
        self.costs.record(key, len(data), cpu_ns * 1e-9)
        response.server_id = self.server_id or ""  # set by start()
        body = response.SerializeToString()
        replied = 0
        try:
            with query:
                if ok:
                    stats.solved += 1
                    query.reply(key_expr, body, encoding=self._response_encoding)
                    if trace is not None:
                        replied = time.perf_counter_ns()
                    if self.publisher is not None:  # after the reply: never delays it
                        self.publisher.offer(served.name if served else "", data, response)
                else:
                    stats.invalid += 1
                    if log.isEnabledFor(logging.DEBUG):
                        log.debug("invalid request on %s: %s", key, response.message)
                    query.reply_err(body, encoding=self._response_encoding)
        except Exception as exc:  # noqa: BLE001 - e.g. the querier went away
            log.debug("reply on %s failed: %s", key, exc)
        if trace is not None:
            trace.add((arrived, handler_start, handler_end, replied, time.perf_counter_ns(),
                       cpu_ns, int(not block)))
        return True


def _finalise(query) -> None:
    """The silent twin's callback: no reply (the answering twin replies)."""
    with query:
        pass


def _quietly(action: Callable[[], object]) -> None:
    try:
        action()
    except Exception as exc:  # noqa: BLE001 - shutdown goes on
        log.debug("shutdown step failed: %s", exc)


def _json_or(config, key: str, default: str) -> str:
    try:
        value = config.get_json(key)
    except Exception:  # noqa: BLE001
        return default
    return default if value in (None, "null") else str(value).strip('"')


def _endpoints(config, section: str) -> list[str]:
    import json

    try:
        value = json.loads(config.get_json(f"{section}/endpoints"))
    except Exception:  # noqa: BLE001
        return []
    if isinstance(value, dict):  # per-mode defaults: {"router": [...], "peer": [...]}
        mode = _json_or(config, "mode", "peer")
        value = value.get(mode, [])
    return [str(v) for v in value]
