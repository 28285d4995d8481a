"""Processes of the service benchmarks: servers on free loopback ports, stopped by their own PID.

Every process here is started by the benchmark and stopped through :meth:`Proc.stop` (SIGTERM to its
PID, SIGKILL after a bounded wait); nothing is ever signalled by name. Scouting stays off (the
server's default, and :mod:`qpredund.bench.echo`'s), so the benchmark never meets another server.
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Sequence

from ..service.process import free_port

#: Longest wait for a process's ready line, s.
READY_TIMEOUT_S = 90.0
#: Longest wait for a process to exit after SIGTERM, s.
STOP_TIMEOUT_S = 20.0


def child_env() -> dict[str, str]:
    """The environment of the benchmark's children: this process's (so the same BLAS settings)."""
    return dict(os.environ)


@dataclass
class Proc:
    """A child process with its stderr lines collected by a thread."""

    process: subprocess.Popen
    endpoint: str
    command: tuple[str, ...]
    lines: list[str] = field(default_factory=list)
    _queue: "queue.Queue[str | None]" = field(default_factory=queue.Queue)

    @property
    def pid(self) -> int:
        return self.process.pid

    def wait_for(self, text: str, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        if any(text in line for line in self.lines):
            return True
        while time.monotonic() < deadline:
            try:
                line = self._queue.get(timeout=0.2)
            except queue.Empty:
                if self.process.poll() is not None:
                    return False
                continue
            if line is None:
                return False
            self.lines.append(line)
            if text in line:
                return True
        return False

    def log(self) -> str:
        while True:
            try:
                line = self._queue.get_nowait()
            except queue.Empty:
                break
            if line is not None:
                self.lines.append(line)
        return "".join(self.lines)

    def stop(self) -> int:
        """SIGTERM to this PID, wait, SIGKILL if it does not exit; returns the exit code."""
        if self.process.poll() is None:
            os.kill(self.process.pid, signal.SIGTERM)
            try:
                return self.process.wait(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                os.kill(self.process.pid, signal.SIGKILL)
        return self.process.wait(timeout=STOP_TIMEOUT_S)

    def __enter__(self) -> "Proc":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _pump(stream, sink: "queue.Queue[str | None]") -> None:
    for line in iter(stream.readline, ""):
        sink.put(line)
    sink.put(None)


def start(arguments: Sequence[str], ready: str, *, attempts: int = 3) -> Proc:
    """Start ``python -m ARGUMENTS --listen tcp/127.0.0.1:<free port>`` and wait for ``ready``.

    Retries with another port when the process exits before it is ready (a port taken meanwhile).
    """
    last = ""
    for _ in range(attempts):
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        command = (sys.executable, "-m", *arguments, "--listen", endpoint)
        process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.PIPE, text=True, env=child_env())
        proc = Proc(process, endpoint, command)
        threading.Thread(target=_pump, args=(process.stderr, proc._queue), daemon=True).start()
        if proc.wait_for(ready, READY_TIMEOUT_S):
            return proc
        proc.stop()
        last = proc.log()
    raise RuntimeError(f"{' '.join(arguments)} did not become ready:\n{last}")


def start_server(*extra: str) -> Proc:
    """``qpredund serve`` (scouting off by default) on a free loopback port."""
    return start(("qpredund", "serve", *extra), " ready: ")


def start_echo(key: str, via_thread: bool = False) -> Proc:
    """The bare Zenoh echo queryable of :mod:`qpredund.bench.echo` on a free loopback port."""
    return start(("qpredund.bench.echo", "--key", key) + (("--via-thread",) if via_thread else ()),
                 "echo ready")
