"""The controller served over Zenoh (``qpredund serve``); the client is :mod:`qpredund.client`, a
scenario's closed loop through the server :mod:`qpredund.remote`.

* :mod:`.keys`: key expressions and encodings, shared with the clients.
* :mod:`.config`: the TOML configuration, the command-line overrides, the Zenoh configuration.
* :mod:`.handlers`: payload in, reply out, without Zenoh (model mode, sessions, warm starts).
* :mod:`.server`: queryables, worker threads, liveliness token, shutdown.
* :mod:`.process`: ``qpredund serve`` as a child process (demo, tests, benchmarks).

The server-side names are imported lazily, so that ``import qpredund.client`` does not load the
robot models.
"""

from __future__ import annotations

from typing import Any

from .config import ConfigError, Defaults, RobotEntry, ServeConfig, load_config, parse_config
from .keys import (
    DEFAULT_ENDPOINT,
    DEFAULT_PREFIX,
    robot_info_key,
    robot_solve_key,
    server_token_key,
    solve_key,
)

__all__ = ["ConfigError", "DEFAULT_ENDPOINT", "DEFAULT_PREFIX", "Defaults", "RobotEntry",
           "ServeConfig", "Server", "load_config", "parse_config", "robot_info_key",
           "robot_solve_key", "server_token_key", "solve_key"]


def __getattr__(name: str) -> Any:
    if name == "Server":
        from .server import Server
        return Server
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
