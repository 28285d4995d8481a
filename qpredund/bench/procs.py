"""Processes of the service benchmarks: servers on free loopback ports, stopped by their own PID.

Every process here is a :class:`~qpredund.service.process.ServerProcess` (started and stopped by
:mod:`qpredund.service.process`: SIGTERM to its PID, SIGKILL after a bounded wait; nothing is ever
signalled by name). Scouting stays off (the server's default, and :mod:`qpredund.bench.echo`'s), so
the benchmark never meets another server.
"""

from __future__ import annotations

import os

from ..service.process import ServerProcess, start_process, start_server as _start_server

#: Longest wait for a process's ready line, s.
READY_TIMEOUT_S = 90.0


def child_env() -> dict[str, str]:
    """The environment of the benchmark's children: this process's (so the same BLAS settings)."""
    return dict(os.environ)


def start_server(*extra: str) -> ServerProcess:
    """``qpredund serve`` (scouting off by default) on a free loopback port."""
    return _start_server(*extra, ready_timeout=READY_TIMEOUT_S)


def start_echo(key: str, via_thread: bool = False, trace: str | None = None) -> ServerProcess:
    """The bare Zenoh echo queryable of :mod:`qpredund.bench.echo` on a free loopback port
    (``trace``: its ``--trace FILE``)."""
    return start_process(("qpredund.bench.echo", "--key", key)
                         + (("--via-thread",) if via_thread else ())
                         + (("--trace", trace) if trace else ()),
                         "echo ready", ready_timeout=READY_TIMEOUT_S)
