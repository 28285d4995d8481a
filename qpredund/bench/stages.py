"""Where a round trip's time goes: timestamps through the server and through a bare echo, one run.

A traced ``qpredund serve --trace-stages`` and a traced echo (:mod:`.echo` ``--trace``) on free
loopback ports, both pinned to one CPU and the benchmark's bare querier (the client) to another
when the machine has two or more (``os.sched_setaffinity``; children inherit it), the requests
interleaved in rounds (the raw-mode 7-DoF payloads of benchmark 4). Every stamp is
``time.perf_counter_ns`` (``CLOCK_MONOTONIC``: one clock for all processes), so per request:

* ``in``: the client's send to the callback (Zenoh: client, TCP loopback, the server's Rust side,
  the queryable thread waking up and taking the GIL);
* ``hand-over``: the callback to the handler (payload bytes, routing; a worker's queue when not
  inline);
* ``handler``: :meth:`~qpredund.service.handlers.RequestHandler.solve`, wall and CPU time;
* ``reply``: the handler's end to ``query.reply`` returned (serialising the response, Zenoh's send);
* ``out``: the reply sent to the client holding the decoded bytes;
* ``rtt``: the client's send to receive.

The echo has ``in``, ``reply`` (its ``query.reply``) and ``out``. Also, in process (no Zenoh):
the same handler on the same payloads back to back, and with the thread idle for
:data:`IDLE_GAP_S` before each call (as in a round trip, where it waits for the next query), in
alternating blocks: a "cold" handler (caches and branch predictors filled by other work, the
CPU woken up) against the "hot" figure of benchmark 4's ``handler_in_process``.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..service import trace as stage_trace
from .common import Progress, say
from .procs import start_echo, start_server
from .sequences import ControlSequence

#: The idle time before each call of the "cold" in-process handler, s.
IDLE_GAP_S = 5e-4


def _median_us(values: Sequence[float] | np.ndarray) -> float | None:
    return float(np.median(values)) / 1e3 if len(values) else None


def _affinity(cpus: set[int]) -> None:
    try:
        os.sched_setaffinity(0, cpus)
    except (AttributeError, OSError):
        pass


def _stages(client: list[tuple[int, int]], records: list[dict[str, int]],
            spans: dict[str, tuple[str, str]]) -> dict[str, Any]:
    """Median (µs) of each span ``(from, to)`` of the joined client and trace records."""
    joined = [{"sent": sent, "received": received, **record}
              for (sent, received), record in zip(client, records[-len(client):])]
    out: dict[str, Any] = {"requests": len(joined)}
    for name, (start, end) in spans.items():
        out[name] = _median_us([j[end] - j[start] for j in joined])
    out["rtt_p99"] = float(np.percentile([j["received"] - j["sent"] for j in joined], 99)) / 1e3
    return out


def handler_idle(payloads: list[bytes], count: int, blocks: int = 6) -> dict[str, Any]:
    """The in-process handler hot (back to back) and after an idle gap, alternating blocks."""
    from ..service import ServeConfig
    from ..service.handlers import PoolCache, RequestHandler, ServedRobot

    config = ServeConfig()
    handler = RequestHandler({e.name: ServedRobot.load(e) for e in config.robots},
                             config.defaults, config.max_sessions)
    pools = PoolCache()
    handler.warm_up(pools)
    n = len(payloads)
    times: dict[str, list[int]] = {"back to back": [], f"after {IDLE_GAP_S * 1e3:g} ms idle": []}
    for i in range(100):
        handler.handle(payloads[i % n], None, pools)
    per_block = max(1, count // blocks)
    clock = time.perf_counter_ns
    for block in range(2 * blocks):
        name = list(times)[block % 2]
        gap = block % 2 == 1
        for i in range(per_block):
            if gap:
                time.sleep(IDLE_GAP_S)
            started = clock()
            handler.handle(payloads[i % n], None, pools)
            times[name].append(clock() - started)
    return {name: {"median_us": _median_us(v), "p90_us": float(np.percentile(v, 90)) / 1e3}
            for name, v in times.items()}


def run(sequence: ControlSequence, payloads: list[bytes], *, rounds: int, per_round: int,
        warmup: int, idle_count: int = 600) -> dict[str, Any]:
    """The ``stages`` section: see the module docstring."""
    from ..service.keys import solve_key
    from .roundtrip import _Querier

    key = solve_key()
    cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    pinned = len(cpus) >= 2
    folder = tempfile.TemporaryDirectory(prefix="qpredund-bench-stages-")
    server_file, echo_file = Path(folder.name) / "server.json", Path(folder.name) / "echo.json"
    if pinned:
        _affinity({cpus[-1]})  # the children inherit it
    say("stages: starting a traced qpredund serve and a traced echo")
    server = start_server("--trace-stages", str(server_file))
    echo = start_echo(key, trace=str(echo_file))
    if pinned:
        _affinity({cpus[0]})
    section: dict[str, Any] = {"pinned": {"servers_cpu": cpus[-1], "client_cpu": cpus[0]}
                               if pinned else None,
                               "server": " ".join(server.command[1:]),
                               "echo": " ".join(echo.command[1:])}
    try:
        to_server, to_echo = _Querier(server.endpoint, key), _Querier(echo.endpoint, key)
        paths: dict[str, Callable[[bytes], bytes]] = {"serve": to_server, "echo": to_echo}
        n = len(payloads)
        for function in paths.values():
            for i in range(warmup):
                function(payloads[i % n])
        client: dict[str, list[tuple[int, int]]] = {name: [] for name in paths}
        clock = time.perf_counter_ns
        names = list(paths)
        with Progress(rounds, "stages") as bar:
            for r in range(rounds):
                for name in names[r % 2:] + names[:r % 2]:
                    function = paths[name]
                    for j in range(per_round):
                        payload = payloads[(r * per_round + j) % n]
                        sent = clock()
                        function(payload)
                        client[name].append((sent, clock()))
                bar.update()
        to_server.close()
        to_echo.close()
    finally:
        server_code, echo_code = server.stop(), echo.stop()
        if pinned:
            _affinity(set(cpus))
    section["exit_codes"] = {"server": server_code, "echo": echo_code}
    records = stage_trace.read(server_file)
    cpu = [r["handler_cpu_ns"] for r in records[-len(client["serve"]):]]
    section["serve"] = _stages(client["serve"], records, {
        "rtt": ("sent", "received"), "in": ("sent", "arrived"),
        "hand-over": ("arrived", "handler_start"), "handler": ("handler_start", "handler_end"),
        "reply": ("handler_end", "replied"), "out": ("replied", "received"),
        "final": ("replied", "finalized")})
    section["serve"]["handler_cpu"] = _median_us(cpu)
    section["serve"]["inline_share"] = float(np.mean(
        [r["inline"] for r in records[-len(client["serve"]):]]))
    section["echo"] = _stages(client["echo"], stage_trace.read(echo_file), {
        "rtt": ("sent", "received"), "in": ("sent", "arrived"), "reply": ("arrived", "replied"),
        "out": ("replied", "received"), "final": ("replied", "finalized")})
    folder.cleanup()
    say("stages: the handler in process, back to back and after an idle gap")
    section["handler_idle"] = handler_idle(payloads, count=max(idle_count, rounds * per_round))
    section["rounds"], section["requests_per_round"] = rounds, per_round
    return section
