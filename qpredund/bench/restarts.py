"""Benchmark 7: the gap in answers while a replica stops, crashes or is replaced.

A control loop (:class:`Prober`: one query every ``PERIOD_S``, from its own thread) runs against
replicated ``qpredund serve`` processes (:class:`Deployment`: free loopback ports, scouting off,
every process stopped by its PID) while one replica, *the one that answered last*, goes away:

* ``graceful``: SIGTERM (the server hands its keys over, drains, closes; :mod:`..service.server`);
* ``crash``: SIGKILL;
* ``rolling``: the README's rolling restart: start a new replica, wait until the client sees its
  liveliness token, SIGTERM the old one.

Topologies (:data:`TOPOLOGIES`): ``peer`` (replicas on their own ports, not connected to each
other; a peer-mode client connected to every one, and to a spare endpoint for the new replica of a
rolling restart), ``client`` (the same, with a client-mode client: it attaches to one replica and
moves to the next endpoint when that one goes), ``router`` (replicas and a client-mode client
connected to one Zenoh router, embedded in this process).

Figures (:class:`Gap`): the longest time between two consecutive answers from the last answer
before the event until the loop ends (ms; a period when nothing goes wrong), and the number of
queries that got no answer. Tests (tests/test_restart.py) assert on these; the benchmark reports
them. Nothing here asserts a time.
"""

from __future__ import annotations

import itertools
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..service.process import ServerProcess, free_port, start_server

#: Period of the control loop, s (100 Hz, the user's control period is 10 ms).
PERIOD_S = 0.01
#: Query timeout of the loop's client, s (a control loop would use less; this keeps one stuck
#: query from hiding the next ones while still counting as unanswered).
QUERY_TIMEOUT_S = 0.5
#: How long the loop keeps running after an event, s (long enough to see an outage).
AFTER_S = 2.0
#: Longest wait for a replica to become visible to the client, s.
VISIBLE_TIMEOUT_S = 20.0
TOPOLOGIES = ("peer", "client", "router")
EVENTS = ("graceful", "crash", "rolling")


@dataclass(frozen=True)
class Probe:
    """One query of the loop: when it was sent and done (monotonic s), who answered (server id,
    None when unanswered) and, unanswered, the exception's class name."""

    sent: float
    done: float
    server_id: str | None
    error: str = ""


class Prober:
    """A control loop in a thread: ``ask()`` every ``period`` s; returns the answering server id
    or raises (unanswered). Use as a context manager; :attr:`probes` grows while it runs."""

    def __init__(self, ask: Callable[[], str], period: float = PERIOD_S) -> None:
        self.ask = ask
        self.period = period
        self.probes: list[Probe] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name="qpredund-prober", daemon=True)

    def _loop(self) -> None:
        due = time.monotonic()
        while not self._stop.is_set():
            sent = time.monotonic()
            try:
                server_id, error = self.ask(), ""
            except Exception as exc:  # noqa: BLE001 - every failure is an unanswered query
                server_id, error = None, type(exc).__name__
            self.probes.append(Probe(sent, time.monotonic(), server_id or None, error))
            due = max(due + self.period, time.monotonic() - self.period)
            self._stop.wait(max(0.0, due - time.monotonic()))

    def last_answer(self) -> str | None:
        """The server id of the latest answered query."""
        for probe in reversed(self.probes):
            if probe.server_id is not None:
                return probe.server_id
        return None

    def wait_answers(self, count: int, timeout: float, by: str | None = None) -> bool:
        """Wait until ``count`` queries were answered (by ``by`` when given) since this call."""
        start = len(self.probes)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            got = [p for p in self.probes[start:] if p.server_id is not None
                   and (by is None or p.server_id == by)]
            if len(got) >= count:
                return True
            time.sleep(self.period)
        return False

    def __enter__(self) -> Prober:
        self._thread.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._stop.set()
        self._thread.join(QUERY_TIMEOUT_S * 4 + 5.0)


@dataclass(frozen=True)
class Gap:
    """The answers around an event (see the module docstring)."""

    longest_ms: float
    unanswered: int
    answered: int
    by: tuple[str, ...]          # server ids that answered, in order of first answer
    errors: tuple[str, ...]      # the distinct exceptions of the unanswered queries

    def as_dict(self) -> dict[str, Any]:
        return {"longest_gap_ms": self.longest_ms, "unanswered": self.unanswered,
                "answered": self.answered, "by": list(self.by), "errors": list(self.errors)}


def gap(probes: Sequence[Probe], since: float) -> Gap:
    """The :class:`Gap` of ``probes`` from the last answer before ``since`` to the end."""
    before = [p for p in probes if p.done < since and p.server_id is not None]
    window = [p for p in probes if p.done >= since]
    answers = ([before[-1].done] if before else [since]) + [
        p.done for p in window if p.server_id is not None]
    longest = max((b - a for a, b in itertools.pairwise(answers)), default=float("inf"))
    if window and window[-1].server_id is None:  # still unanswered at the end: at least this long
        longest = max(longest, window[-1].done - answers[-1])
    by: list[str] = []
    for p in window:
        if p.server_id is not None and p.server_id not in by:
            by.append(p.server_id)
    errors = sorted({p.error for p in window if p.server_id is None})
    return Gap(1e3 * longest, sum(p.server_id is None for p in window),
               sum(p.server_id is not None for p in window), tuple(by), tuple(errors))


#: The clients' reconnection back-off (Zenoh's default starts at 1 s and grows to 4 s): a peer
#: client connects to a replica that came up on one of its endpoints within 0.1-0.5 s.
CLIENT_RETRY = {"connect": {"retry": {"period_init_ms": 100, "period_max_ms": 500,
                                      "period_increase_factor": 2}}}


@dataclass
class Deployment:
    """Replicas (and, for ``router``, an embedded Zenoh router) on free loopback ports.

    ``peer`` and ``client``: ``slots`` fixed endpoints; each replica listens on a free one and
    connects nowhere; the clients (peer or client mode) connect to every slot (a free slot is where
    the next replica of a rolling restart starts; Zenoh keeps retrying it). ``router``: one router
    in this process; replicas (peer mode) and clients (client mode) connect to it.
    """

    topology: str
    slots: int = 3
    server_args: tuple[str, ...] = ("--workers", "1")
    replicas: dict[str, ServerProcess] = field(default_factory=dict)
    ports: list[int] = field(default_factory=list)
    router_endpoint: str = ""
    _router: Any = None
    _count: int = 0

    def __post_init__(self) -> None:
        if self.topology not in TOPOLOGIES:
            raise ValueError(f"topology: {self.topology!r} not in {TOPOLOGIES}")
        if self.topology == "router":
            import zenoh

            from ..service.config import zenoh_config

            self.router_endpoint = f"tcp/127.0.0.1:{free_port()}"
            self._router = zenoh.open(zenoh_config(mode="router", listen=[self.router_endpoint]))
        else:
            self.ports = [free_port() for _ in range(self.slots)]

    def start(self) -> str:
        """Start a replica (``r1``, ``r2``, ...) on a free slot; its server id."""
        self._count += 1
        name = f"r{self._count}"
        args = [*self.server_args, "--server-id", name]
        port = None
        if self.topology == "router":
            args += ["--connect", self.router_endpoint]
        else:
            used = {process.port for process in self.replicas.values()}
            free = [p for p in self.ports if p not in used]
            if not free:
                raise RuntimeError(f"all {self.slots} slots are in use")
            port = free[0]
        self.replicas[name] = start_server(*args, port=port)
        return name

    def client_endpoints(self) -> list[str]:
        if self.topology == "router":
            return [self.router_endpoint]
        return [f"tcp/127.0.0.1:{port}" for port in self.ports]

    def client_mode(self) -> str:
        return "peer" if self.topology == "peer" else "client"

    def client_config(self, path) -> str:
        """Write the clients' Zenoh file (:data:`CLIENT_RETRY`) to ``path``; its path."""
        import json

        with open(path, "w", encoding="utf-8") as out:
            json.dump(CLIENT_RETRY, out)
        return str(path)

    def client(self, config_path, timeout: float = QUERY_TIMEOUT_S, **options: Any):
        """A :class:`~qpredund.client.Client` of this deployment (endpoints, mode, back-off)."""
        from ..client import Client

        return Client(connect=self.client_endpoints(), mode=self.client_mode(), timeout=timeout,
                      zenoh_config_file=self.client_config(config_path), **options)

    def watcher(self, config_path):
        """A client that sees every replica's token (the operator's view of a rolling restart):
        the deployment's own client, except that a client-mode client sees only the replica it is
        attached to, so ``client`` gets a peer-mode one on the same endpoints."""
        from ..client import Client

        if self.topology != "client":
            return self.client(config_path)
        return Client(connect=self.client_endpoints(), mode="peer", timeout=QUERY_TIMEOUT_S,
                      zenoh_config_file=self.client_config(config_path))

    def stop(self, name: str, signum: int = signal.SIGTERM) -> int:
        """Signal a replica by its PID, wait for its exit; its exit code."""
        return self.replicas.pop(name).stop(signum)

    def close(self) -> None:
        for name in list(self.replicas):
            process = self.replicas.pop(name)
            if process.process.poll() is None:
                process.stop(signal.SIGKILL)
        if self._router is not None:
            self._router.close()
            self._router = None

    def __enter__(self) -> Deployment:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def wait_visible(client, server_id: str, timeout: float = VISIBLE_TIMEOUT_S) -> float:
    """Wait until ``client.servers()`` lists ``server_id`` (its liveliness token); seconds waited
    (raises TimeoutError). The rolling restart's "wait for the new replica's token"."""
    started = time.monotonic()
    while time.monotonic() - started < timeout:
        if server_id in client.servers(timeout=1.0):
            return time.monotonic() - started
        time.sleep(0.05)
    raise TimeoutError(f"replica {server_id} not visible to the client within {timeout:g} s")


def client_asker(client, request) -> Callable[[], str]:
    """``ask`` for :class:`Prober`: one ``client.solve(request)``; the answer's ``server_id``."""
    def ask() -> str:
        return client.solve(request).server_id
    return ask


def run_event(deployment: Deployment, client, event: str, after: float = AFTER_S,
              watcher=None) -> dict:
    """One event against the replica that answered ``client`` last; its :class:`Gap` and timings.

    The deployment must have at least two replicas up (one for ``rolling``), all visible to
    ``watcher`` (default ``client``), which also waits for the new replica of a rolling restart.
    """
    from ..examples import paper_example

    if event not in EVENTS:
        raise ValueError(f"event: {event!r} not in {EVENTS}")
    with Prober(client_asker(client, paper_example(qdot_limit=0.12))) as prober:
        if not prober.wait_answers(5, VISIBLE_TIMEOUT_S):
            raise RuntimeError(f"no answers before the event: {prober.probes[-3:]}")
        new = None
        since = time.monotonic()
        if event == "rolling":
            new = deployment.start()
            waited = wait_visible(watcher or client, new)
        victim = prober.last_answer()
        assert victim is not None
        stop_at = time.monotonic()
        if event != "rolling":
            since = stop_at
        code = deployment.stop(victim, signal.SIGKILL if event == "crash" else signal.SIGTERM)
        stopped = time.monotonic() - stop_at
        time.sleep(after)
    result = gap(prober.probes, since).as_dict()
    slowest = max((p for p in prober.probes if p.done >= since), key=lambda p: p.done - p.sent)
    result.update(event=event, victim=victim, exit_code=code, stop_s=stopped,
                  queries=len(prober.probes), stop_at_s=stop_at - since,
                  slowest_query_ms=1e3 * (slowest.done - slowest.sent),
                  slowest_query_at_s=slowest.sent - since)
    if new is not None:
        result.update(new=new, visible_after_s=waited)
    return result


def run(topologies: Sequence[str] = TOPOLOGIES, rounds: int = 3,
        after: float = AFTER_S) -> dict[str, Any]:
    """``rounds`` of each event in each topology, with the project's Python Client (its one
    retry on an empty reply, as a user runs it), ``after`` s of loop after each event."""
    import tempfile

    results: dict[str, Any] = {"period_ms": PERIOD_S * 1e3, "rounds": rounds,
                               "query_timeout_s": QUERY_TIMEOUT_S, "after_s": after}
    with tempfile.TemporaryDirectory() as folder:
        for topology in topologies:
            rows: dict[str, list[dict]] = {event: [] for event in EVENTS}
            with Deployment(topology) as deployment:
                deployment.start()
                deployment.start()
                with deployment.client(f"{folder}/client.json5") as client, \
                        deployment.watcher(f"{folder}/watcher.json5") as watcher:
                    for _round in range(rounds):
                        for event in EVENTS:
                            for name in list(deployment.replicas):
                                wait_visible(watcher, name)
                            rows[event].append(run_event(deployment, client, event,
                                                         after=after, watcher=watcher))
                            if event != "rolling":  # back to two replicas
                                deployment.start()
            results[topology] = summary(rows)
    return results


def summary(rows: dict[str, list[dict]]) -> dict[str, Any]:
    """Per event: the longest gap and the unanswered queries over its runs, and the runs."""
    return {event: {"longest_gap_ms": max(r["longest_gap_ms"] for r in runs),
                    "unanswered": sum(r["unanswered"] for r in runs), "runs": runs}
            for event, runs in rows.items() if runs}
