"""Exception types, one per kind of failure, all under :class:`QpredundError`.

Every exception raised at the edge names the offending field and its value, so that the service can
turn it into an error reply that tells the client exactly what to fix. Which wire status each kind
of error gets is one table, :data:`qpredund.wire.ERROR_TO_PROTO`, looked up by the exception's
type; the types a request can meet are defined here, below the wire. The whole tree:

* :class:`InvalidProblem` (and :class:`InvalidRequest`), :class:`InvalidScenario`,
  :class:`StaleWorld`: errors of a request, ``STATUS_INVALID_REQUEST``;
* ``qpredund.service.config.ConfigError``: a bad server configuration (at start-up, no reply);
* ``qpredund.service.handlers.SessionBusy``: a session in use on another thread (the request is
  queued, not answered with an error);
* ``qpredund.client.ClientError`` (``ServiceError``, ``ServiceTimeout``, ``ServiceUnavailable``,
  ``ProtocolError``) and ``qpredund.remote.RobotMismatch``: the client's side;
* ``qpredund.service.process.ServerStartError``, ``qpredund.viewer.ViewerUnavailable``: a server
  or viewer that cannot start.

Any other exception that reaches the service is its own fault: an internal error
(``STATUS_SOLVER_FAILED``).
"""

from __future__ import annotations


class QpredundError(Exception):
    """Base class of every exception raised by qpredund."""


class InvalidProblem(QpredundError, ValueError):
    """A :class:`~qpredund.Problem` (or a request that becomes one) is malformed.

    Raised for wrong shapes, non-finite values, negative weights, ``qdot_min > qdot_max``, an empty
    joint space and sizes over the limits. The message names the field and the values.
    """


class InvalidRequest(InvalidProblem):
    """A wire request is malformed beyond the problem it describes (unparseable bytes, unknown
    robot or control point, a field that does not belong to the request's mode)."""


class InvalidScenario(QpredundError, ValueError):
    """A scenario file or robot description is malformed; the message names the key."""


class StaleWorld(QpredundError):
    """A request named a world that the server holds, but older than its ``max_age``.

    ``name``, ``stamp`` (s) and ``seq`` are the held world's; ``age`` (s since the server received
    it) and ``max_age`` in s; the message says where a fresh one is published (``key``). What the
    reply is depends on the server's ``stale`` policy (:mod:`qpredund.service.world`).
    """

    def __init__(self, name: str, stamp: float, seq: int, age: float, max_age: float,
                 key: str) -> None:
        self.name = name
        self.stamp = stamp
        self.seq = seq
        self.age = age
        self.max_age = max_age
        super().__init__(f"world: {name!r} is stale: received {age:.3f} s ago > max_age "
                         f"{max_age:g} s (stamp {stamp:.6f}, seq {seq}); publish a fresh World "
                         f"on {key}")
