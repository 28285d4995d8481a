"""Benchmark 5: the resident size of a server holding 100 warm client sessions.

A fresh ``qpredund serve`` (free loopback port, scouting off, stopped by its PID); its resident set
size (psutil ``rss``) is read when it is ready, after one solve without ``client_id`` (imports and
the workers' shared Controllers warm), and after requests with 100 distinct ``client_id`` values
(each gets a warm Controller of its own; ``max_sessions`` defaults to 256 so none is evicted), each
session solving a few steps of the 7-DoF sequence.
"""

from __future__ import annotations

import time
from typing import Any

from .common import say
from .procs import start_server
from .sequences import ControlSequence


def _rss(pid: int) -> int:
    import psutil

    return int(psutil.Process(pid).memory_info().rss)


def run(sequence: ControlSequence, *, sessions: int = 100, steps_per_session: int = 3) -> dict[str, Any]:
    try:
        import psutil  # noqa: F401
    except ImportError:
        return {"skipped": "psutil is not installed (pip install -e '.[bench]')"}
    from ..client import Client

    say(f"memory: a server with {sessions} sessions")
    server = start_server()
    section: dict[str, Any] = {"sessions": sessions, "steps_per_session": steps_per_session}
    mib = 1024.0 * 1024.0
    try:
        time.sleep(0.5)
        ready = _rss(server.pid)
        with Client(connect=[server.endpoint], timeout=10.0) as client:
            problems = sequence.problems
            client.solve(problems[0], client_id="")
            first = _rss(server.pid)
            for s in range(sessions):
                for k in range(steps_per_session):
                    client.solve(problems[(s + k) % len(problems)], client_id=f"bench-memory-{s}")
            time.sleep(0.2)
            after = _rss(server.pid)
        section.update({"rss_ready_mib": ready / mib, "rss_after_first_solve_mib": first / mib,
                        "rss_with_sessions_mib": after / mib,
                        "per_session_kib": (after - first) / sessions / 1024.0})
    finally:
        section["server_exit_code"] = server.stop()
    return section
