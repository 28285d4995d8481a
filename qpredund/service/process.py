"""``qpredund serve`` as a child process on a free loopback port (the demo, the tests, benchmarks).

::

    from qpredund.service.process import start_server

    with start_server() as server:              # waits for the "ready" log line
        with Client(connect=[server.endpoint]) as client:
            ...
    # leaving the block sends SIGTERM to the server's PID (SIGKILL if it does not exit in time)

    server = start_server("--workers", "1", config=path)
    assert server.stop() == 0                   # the exit code

Scouting stays off (the server's default), so such servers never see each other; every wait is
bounded, and a process is only ever signalled through its own PID.
"""

from __future__ import annotations

import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import QpredundError

#: Longest wait for a server's "ready" line, s (imports and robot loading take ~1-2 s).
READY_TIMEOUT_S = 60.0
#: Longest wait for a server to exit after a signal, s.
STOP_TIMEOUT_S = 20.0
READY_MARK = " ready: "


class ServerStartError(QpredundError, RuntimeError):
    """``qpredund serve`` exited or stayed silent instead of printing its "ready" line."""


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that was free a moment ago (the OS picks it; the caller may still race)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


@dataclass
class ServerProcess:
    """A running ``qpredund serve``: its process, its endpoint and its stderr lines so far."""

    process: subprocess.Popen
    endpoint: str
    port: int
    args: tuple[str, ...]
    lines: list[str] = field(default_factory=list)
    _queue: queue.Queue[str | None] = field(default_factory=queue.Queue)

    @property
    def pid(self) -> int:
        return self.process.pid

    @property
    def command(self) -> tuple[str, ...]:
        """The command line it was started with."""
        return self.args

    @property
    def log(self) -> str:
        self._drain()
        return "".join(self.lines)

    def _drain(self) -> None:
        while True:
            try:
                line = self._queue.get_nowait()
            except queue.Empty:
                return
            if line is not None:
                self.lines.append(line)

    def wait_for_line(self, text: str, timeout: float) -> bool:
        """Wait until a stderr line contains ``text``; False on timeout or when the process ends."""
        deadline = time.monotonic() + timeout
        if any(text in line for line in self.lines):
            return True
        while time.monotonic() < deadline:
            try:
                line = self._queue.get(timeout=min(0.2, max(0.0, deadline - time.monotonic())))
            except queue.Empty:
                if self.process.poll() is not None and self._queue.empty():
                    return False
                continue
            if line is None:
                return False
            self.lines.append(line)
            if text in line:
                return True
        return False

    def send(self, signum: int) -> None:
        """Send ``signum`` to this server's PID (never to anything else)."""
        if self.process.poll() is None:
            os.kill(self.process.pid, signum)

    def stop(self, signum: int = signal.SIGTERM, timeout: float = STOP_TIMEOUT_S) -> int:
        """Signal the server, wait for it to exit and return its exit code (SIGKILL on timeout)."""
        self.send(signum)
        try:
            code = self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.send(signal.SIGKILL)
            code = self.process.wait(timeout=timeout)
        self._drain()
        return code

    def __enter__(self) -> ServerProcess:
        return self

    def __exit__(self, *exc_info) -> None:
        if self.process.poll() is None:
            self.stop()


def _pump(stream, sink: queue.Queue[str | None]) -> None:
    for line in iter(stream.readline, ""):
        sink.put(line)
    sink.put(None)


def start_process(module_args: Sequence[str], ready_mark: str, *trailing: str,
                  port: int | None = None, host: str = "127.0.0.1",
                  env: dict[str, str] | None = None, ready_timeout: float = READY_TIMEOUT_S,
                  attempts: int = 3) -> ServerProcess:
    """Start ``python -m MODULE_ARGS --listen tcp/<host>:<port> TRAILING...``; wait until a stderr
    line contains ``ready_mark``.

    ``port`` None picks a free one (and retries with another when the process cannot bind it).
    Raises :class:`ServerStartError` with the process's log when it does not become ready.
    """
    last_log = ""
    command: list[str] = []
    for _attempt in range(attempts if port is None else 1):
        chosen = free_port(host) if port is None else port
        endpoint = f"tcp/{host}:{chosen}"
        command = [sys.executable, "-m", *module_args, "--listen", endpoint, *trailing]
        process = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            text=True, env={**os.environ, **(env or {})})
        server = ServerProcess(process, endpoint, chosen, tuple(command))
        threading.Thread(target=_pump, args=(process.stderr, server._queue), daemon=True).start()
        if server.wait_for_line(ready_mark, ready_timeout):
            return server
        if process.poll() is None:
            server.stop(signal.SIGKILL)
        else:
            process.wait()
        last_log = server.log
    raise ServerStartError(f"{' '.join(command)} did not become ready\n{last_log}")


def start_server(*args: str, config: str | Path | None = None, port: int | None = None,
                 host: str = "127.0.0.1", env: dict[str, str] | None = None,
                 ready_timeout: float = READY_TIMEOUT_S, attempts: int = 3) -> ServerProcess:
    """Start ``qpredund serve --listen tcp/<host>:<port> [--config FILE] ARGS...``; wait for ready.

    ``port`` None picks a free one (and retries with another when the server cannot bind it).
    Extra ``args`` go to ``qpredund serve`` as they are (e.g. ``"--workers", "1"``). Raises
    :class:`ServerStartError` with the server's log when it does not become ready.
    """
    trailing = (["--config", str(config)] if config is not None else []) + list(args)
    return start_process(("qpredund", "serve"), READY_MARK, *trailing, port=port, host=host,
                         env=env, ready_timeout=ready_timeout, attempts=attempts)


def endpoints(*servers: ServerProcess) -> Sequence[str]:
    return [server.endpoint for server in servers]
