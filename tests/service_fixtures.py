"""Real ``qpredund serve`` processes on free loopback ports, for integration tests.

Reusable by any test module (the tests directory is on ``sys.path`` under pytest)::

    from service_fixtures import start_server, free_port, service_server

    with start_server() as server:              # waits for the "ready" log line
        with Client(connect=[server.endpoint]) as client:
            ...
    # leaving the block sends SIGTERM to the server's PID (SIGKILL if it does not exit in time)

    server = start_server("--workers", "1", config=path)
    assert server.stop() == 0                   # the exit code

The helpers live in :mod:`qpredund.service.process` (the demo uses them too). Scouting stays off
(the server's default), so tests never see each other's servers; every wait is bounded, and
processes are only ever stopped through their own PID. The pytest fixture ``service_server`` gives
one default server (planar3 and panda) shared by a test module: import it into the module.
"""

from __future__ import annotations

from typing import Iterator

import pytest

from qpredund.service.process import (READY_TIMEOUT_S, STOP_TIMEOUT_S, ServerProcess,  # noqa: F401
                                      ServerStartError, endpoints, free_port, start_server)


@pytest.fixture(scope="module")
def service_server() -> Iterator[ServerProcess]:
    """One default server (planar3 and panda) for the tests of a module."""
    server = start_server()
    try:
        yield server
    finally:
        server.stop()
