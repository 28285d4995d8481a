"""Exception types, one per kind of failure.

Every exception raised at the edge names the offending field and its value, so that the service can
turn it into a ``STATUS_INVALID_REQUEST`` reply that tells the client exactly what to fix.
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
