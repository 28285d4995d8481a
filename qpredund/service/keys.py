"""The key expressions and encodings of the service, shared by the server and the clients.

With the default prefix ``qpredund``:

* ``qpredund/solve``: raw mode, the request carries the Jacobians.
* ``qpredund/robots/<name>/solve``: model mode, the server builds the Jacobians from ``q``.
* ``qpredund/robots/<name>/info``: a ``RobotInfo`` message.
* ``qpredund/servers/<id>``: a liveliness token per running server.

Replies carry ``SolveResponse`` (``RobotInfo`` for ``info``) bytes; error replies carry a
``SolveResponse`` too, with the encoding :data:`RESPONSE_ENCODING`, so that a client can tell them
from the errors Zenoh makes itself (a timeout is an error reply whose payload is ``Timeout``).
"""

from __future__ import annotations

import re

DEFAULT_PREFIX = "qpredund"
#: Default endpoint of ``qpredund serve`` and of the clients.
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
#: Encoding of every SolveResponse the server sends (normal and error replies).
RESPONSE_ENCODING = "application/protobuf;qpredund.v1.SolveResponse"
#: Encoding of RobotInfo replies.
INFO_ENCODING = "application/protobuf;qpredund.v1.RobotInfo"
#: Encoding of FkResponse replies.
FK_ENCODING = "application/protobuf;qpredund.v1.FkResponse"

#: A robot name or server id is one key chunk: no ``/``, no wildcard or special characters.
_CHUNK = re.compile(r"^[A-Za-z0-9_.\-]+$")
#: A prefix is one or more chunks separated by ``/``.
_PREFIX = re.compile(r"^[A-Za-z0-9_.\-]+(/[A-Za-z0-9_.\-]+)*$")


def valid_chunk(name: str) -> bool:
    """True when ``name`` can be one chunk of a key expression (robot names, server ids)."""
    return bool(_CHUNK.match(name))


def valid_prefix(prefix: str) -> bool:
    return bool(_PREFIX.match(prefix))


def solve_key(prefix: str = DEFAULT_PREFIX) -> str:
    return f"{prefix}/solve"


def robots_root(prefix: str = DEFAULT_PREFIX) -> str:
    return f"{prefix}/robots"


def robot_solve_key(robot: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{prefix}/robots/{robot}/solve"


def robot_info_key(robot: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{prefix}/robots/{robot}/info"


def robot_fk_key(robot: str, prefix: str = DEFAULT_PREFIX) -> str:
    """``<prefix>/robots/<robot>/fk``: forward kinematics (``FkRequest`` -> ``FkResponse``)."""
    return f"{robots_root(prefix)}/{robot}/fk"


def server_token_key(server_id: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{prefix}/servers/{server_id}"
