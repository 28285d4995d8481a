"""The Zenoh server: queryables, worker threads, the liveliness token, clean shutdown.

Threads: Zenoh runs each queryable's callback on its own thread. The solve callbacks only put the
query on one shared queue (a bounded number may wait: beyond ``max_pending`` a query is refused at
once with an error reply); ``workers`` threads take queries from it, each with its own Controllers,
so one slow request holds one worker and no other request. ``info`` replies and the answers about
unknown robots are constant-time and sent from the callback itself.

Queryables (``complete=True``, so that with several replicas on a key one of them answers):

* ``<prefix>/solve`` (raw mode) and ``<prefix>/robots/<name>/solve`` (model mode) per robot;
* ``<prefix>/robots/<name>/info`` per robot;
* a subscriber on ``<prefix>/worlds/*/obstacles``: the latest ``World`` per name
  (:mod:`qpredund.service.world`), with a liveliness token ``<prefix>/worlds/<name>/servers/<id>``
  while it is held;
* ``<prefix>/robots/**`` (not complete): answers a key of a robot this server does not serve with
  an error reply naming the served robots. Zenoh routes a query to a complete queryable when one
  matches, so on a network where another replica serves the robot, that replica answers; a client
  that gets both an error and a normal reply keeps the normal one (:mod:`qpredund.client` does).

Every query is finalised (``with query:``), so a client never waits for its timeout after a reply.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

from .._generated.qpredund.v1 import controller_pb2 as pb
from .config import ServeConfig, server_zenoh_config
from ..robots.observability import describe_unseen
from .handlers import PoolCache, RequestHandler, ServedRobot, forward_kinematics
from .world import WorldStore, world_name_of_key, world_token_key, worlds_selector
from .keys import (FK_ENCODING, INFO_ENCODING, RESPONSE_ENCODING, robot_fk_key, robot_info_key,
                   robot_solve_key, robots_root, server_token_key, solve_key)

log = logging.getLogger("qpredund.service")

#: Longest wait for the workers to finish their current solve at shutdown, s.
JOIN_TIMEOUT_S = 10.0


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

    def __init__(self, config: ServeConfig) -> None:
        self.config = config
        self.robots = {entry.name: ServedRobot.load(entry) for entry in config.robots}
        for served in self.robots.values():
            if served.unseen_joints:
                log.warning("robot %r: %s", served.name, describe_unseen(served.unseen_joints))
        self.worlds = WorldStore(config.worlds, on_held=self._world_held)
        self.handler = RequestHandler(self.robots, config.defaults, config.max_sessions,
                                      self.worlds)
        self._world_tokens: dict[str, object] = {}
        self._world_lock = threading.Lock()
        self.stats = ServerStats()
        self.server_id: str | None = None
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._workers: list[threading.Thread] = []
        self._declared: list = []
        self._session = None
        self._stop = threading.Event()
        self._closed = False
        self._zenoh = None

    # -- life cycle ----------------------------------------------------------------------------

    def start(self) -> "Server":
        import zenoh

        self._zenoh = zenoh
        config = self.config
        self._response_encoding = zenoh.Encoding(RESPONSE_ENCODING)
        self._info_encoding = zenoh.Encoding(INFO_ENCODING)
        zconfig = server_zenoh_config(config)
        self._session = zenoh.open(zconfig)
        self.server_id = config.server_id or str(self._session.zid())
        log.info("started id=%s mode=%s listen=%s connect=%s prefix=%s robots=%s workers=%d",
                 self.server_id, _json_or(zconfig, "mode", "peer"),
                 ",".join(_endpoints(zconfig, "listen")) or "-",
                 ",".join(_endpoints(zconfig, "connect")) or "-", config.prefix,
                 ",".join(self.robots), config.workers)
        for index in range(config.workers):
            pools = PoolCache()
            self.handler.warm_up(pools)
            thread = threading.Thread(target=self._work, args=(pools,),
                                      name=f"qpredund-worker-{index}", daemon=True)
            thread.start()
            self._workers.append(thread)
        prefix = config.prefix
        session = self._session
        self._declared.append(session.declare_queryable(
            solve_key(prefix), self._enqueuer(solve_key(prefix), None), complete=True))
        for name, served in self.robots.items():
            key = robot_solve_key(name, prefix)
            self._declared.append(session.declare_queryable(
                key, self._enqueuer(key, served), complete=True))
            info_key = robot_info_key(name, prefix)
            self._declared.append(session.declare_queryable(
                info_key, self._info_replier(info_key, served.info().SerializeToString()),
                complete=True))
            fk_key = robot_fk_key(name, prefix)
            self._declared.append(session.declare_queryable(
                fk_key, self._fk_replier(fk_key, served), complete=True))
        self._declared.append(session.declare_queryable(
            f"{robots_root(prefix)}/**", self._unknown_robot, complete=False))
        self._declared.append(session.declare_subscriber(worlds_selector(prefix),
                                                         self._on_world))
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
        """Undeclare everything, let the workers finish what is queued, close the session."""
        if self._closed:
            return
        self._closed = True
        for entity in reversed(self._declared):
            _quietly(entity.undeclare)
        token = getattr(self, "_token", None)
        if token is not None:
            _quietly(token.undeclare)
        with self._world_lock:
            for world_token in self._world_tokens.values():
                _quietly(world_token.undeclare)
            self._world_tokens.clear()
        for _ in self._workers:
            self._queue.put(None)
        deadline = time.monotonic() + JOIN_TIMEOUT_S
        for thread in self._workers:
            thread.join(max(0.0, deadline - time.monotonic()))
        if self._session is not None:
            _quietly(self._session.close)
        stats = self.stats
        log.info("stopped (%s): %d solved, %d invalid, %d refused, %d internal errors, up %.1f s",
                 reason, stats.solved, stats.invalid, stats.refused, stats.internal_errors,
                 time.monotonic() - stats.started_at)

    def __enter__(self) -> "Server":
        return self.start()

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- callbacks (Zenoh threads: hand over, never block) ------------------------------------

    def _enqueuer(self, key: str, served: ServedRobot | None) -> Callable:
        put, size, limit = self._queue.put, self._queue.qsize, self.config.max_pending
        key_expr = self._zenoh.KeyExpr(key)  # parsed once, not per reply

        def enqueue(query) -> None:
            if size() >= limit:
                self._refuse(query)
            else:
                put((key_expr, served, query))
        return enqueue

    def _refuse(self, query) -> None:
        self.stats.refused += 1
        response = pb.SolveResponse(
            status=pb.STATUS_SOLVER_FAILED,
            message=f"server busy: {self.config.max_pending} requests queued; retry later")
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
        encoding = self._zenoh.Encoding(FK_ENCODING)
        error_encoding = self._response_encoding

        def reply(query) -> None:
            try:
                with query:
                    payload = query.payload
                    ok, body = forward_kinematics(b"" if payload is None else payload.to_bytes(),
                                                  served)
                    if ok:
                        query.reply(key, body, encoding=encoding)
                    else:
                        query.reply_err(body, encoding=error_encoding)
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
                query.reply_err(pb.SolveResponse(status=pb.STATUS_INVALID_REQUEST,
                                                 message=message).SerializeToString(),
                                encoding=self._response_encoding)
        except Exception as exc:  # noqa: BLE001
            log.debug("unknown-robot reply failed: %s", exc)

    def _on_world(self, sample) -> None:
        """A ``World`` published on ``<prefix>/worlds/<name>/obstacles``: keep it (parsed here,
        once, not per request)."""
        try:
            name = world_name_of_key(str(sample.key_expr), self.config.prefix)
            if name is not None:
                payload = sample.payload
                self.worlds.receive(name, b"" if payload is None else payload.to_bytes())
        except Exception as exc:  # noqa: BLE001 - a bad sample must not hurt the subscriber
            log.warning("world sample on %s failed: %s", sample.key_expr, exc)

    def _world_held(self, name: str, held: bool) -> None:
        """Declare (``held``) or undeclare the world's liveliness token."""
        with self._world_lock:
            if self._closed or self._session is None:
                return
            token = self._world_tokens.pop(name, None)
            if token is not None:
                _quietly(token.undeclare)
            if held:
                self._world_tokens[name] = self._session.liveliness().declare_token(
                    world_token_key(name, self.server_id, self.config.prefix))

    # -- workers ------------------------------------------------------------------------------

    def _work(self, pools: PoolCache) -> None:
        get, handle, stats = self._queue.get, self.handler.solve, self.stats
        encoding = self._response_encoding
        while True:
            item = get()
            if item is None:
                return
            key, served, query = item
            try:
                with query:
                    try:
                        payload = query.payload
                        data = b"" if payload is None else payload.to_bytes()
                        response, ok = handle(data, served, pools)
                    except Exception as exc:  # noqa: BLE001 - a bug must not kill the worker
                        stats.internal_errors += 1
                        log.error("internal error on %s: %s: %s", key, type(exc).__name__, exc,
                                  exc_info=log.isEnabledFor(logging.DEBUG))
                        response, ok = pb.SolveResponse(
                            status=pb.STATUS_SOLVER_FAILED,
                            message=f"internal error: {type(exc).__name__}: {exc}"), False
                    body = response.SerializeToString()
                    if ok:
                        stats.solved += 1
                        query.reply(key, body, encoding=encoding)
                    else:
                        stats.invalid += 1
                        if log.isEnabledFor(logging.DEBUG):
                            log.debug("invalid request on %s: %s", key, response.message)
                        query.reply_err(body, encoding=encoding)
            except Exception as exc:  # noqa: BLE001 - e.g. the querier went away
                log.debug("reply on %s failed: %s", key, exc)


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
