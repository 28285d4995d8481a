"""``qpredund serve --publish-state``: each solved step as a ``StepState`` on
``<prefix>/state/<robot>`` (``<prefix>/state/raw`` for raw mode), for viewers.

The request path never waits for it. After a worker has sent its reply it calls
:meth:`StatePublisher.offer`, which only stores ``(request bytes, response, time)`` in the robot's
one-place mailbox, replacing (dropping) any state not yet published: no lock, no queue, no wake-up
of another thread, so a worker pays a dictionary assignment per request. One publisher thread
wakes ``rate_hz`` times per second, takes what the mailboxes hold, parses those requests (only
those, and only there) and publishes one ``StepState`` per robot; ``StepState.skipped`` says how
many states of that robot were replaced since the last one. A viewer at 30 Hz sees the arm move
while a 1 kHz control loop is served at full speed. With several clients on one robot, each period
publishes the state of whichever was solved last (the key carries the robot, the message the
``client_id``).
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

from .._generated.qpredund.v1 import controller_pb2 as pb
from ..errors import QpredundError

log = logging.getLogger("qpredund.service")

#: Content type of the published samples.
STATE_ENCODING = "application/protobuf;qpredund.v1.StepState"
#: The key chunk of raw-mode states.
RAW_ROBOT = "raw"


def state_key(robot: str, prefix: str) -> str:
    """``<prefix>/state/<robot>`` (``raw`` for raw mode, ``robot`` empty)."""
    return f"{prefix}/state/{robot or RAW_ROBOT}"


@dataclass(frozen=True)
class PublishOptions:
    """``rate_hz``: most states published per second per robot."""

    rate_hz: float = 30.0

    def __post_init__(self) -> None:
        if not (self.rate_hz > 0 and self.rate_hz <= 1000):
            raise QpredundError(f"publish rate: expected 0 < rate <= 1000 Hz, got {self.rate_hz!r}")


def step_state(robot: str, request: pb.SolveRequest, response: pb.SolveResponse,
               stamp: float, skipped: int = 0) -> pb.StepState:
    """The ``StepState`` of one solved request and its reply."""
    state = pb.StepState(robot=robot, client_id=request.client_id, seq=request.seq, stamp=stamp,
                         q=request.q, qdot=response.qdot, status=response.status,
                         task_scale=response.task_scale,
                         active_constraints=response.active_constraints,
                         active_bounds=response.active_bounds, ee_velocity=request.ee_velocity,
                         obstacles=request.obstacles, skipped=skipped,
                         solve_time_us=response.solve_time_us, world=response.world,
                         world_stamp=response.world_stamp, world_seq=response.world_seq,
                         world_age=response.world_age)
    # the request's terms, or the references the server computed from the obstacles
    for term in request.terms or response.references:
        state.references.add(point=term.point, velocity=term.velocity, weight=term.weight)
    return state


class StatePublisher:
    """The mailboxes and the publisher thread (see the module docstring)."""

    def __init__(self, session: Any, prefix: str, options: PublishOptions) -> None:
        import zenoh

        self.options = options
        self.prefix = prefix
        self.published = 0
        self._session = session
        self._encoding = zenoh.Encoding(STATE_ENCODING)
        self._mailbox: dict[str, tuple[bytes, pb.SolveResponse, float]] = {}
        self._offered: dict[str, int] = {}     # per robot, not thread-exact (a count only)
        self._reported: dict[str, int] = {}
        self._publishers: dict[str, Any] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="qpredund-publish", daemon=True)

    def start(self) -> StatePublisher:
        self._thread.start()
        return self

    def offer(self, robot: str, payload: bytes, response: pb.SolveResponse) -> None:
        """Hand one solved step over: it replaces the robot's unpublished state (never blocks)."""
        self._mailbox[robot] = (payload, response, time.time())
        self._offered[robot] = self._offered.get(robot, 0) + 1

    def flush(self) -> int:
        """Publish what the mailboxes hold now; the number of states published."""
        count = 0
        for robot in list(self._mailbox):
            item = self._mailbox.pop(robot, None)
            if item is None:
                continue
            payload, response, stamp = item
            try:
                request = pb.SolveRequest.FromString(payload)
            except Exception:  # noqa: BLE001 - the worker has answered it already
                continue
            offered = self._offered.get(robot, 0)
            skipped = max(0, offered - self._reported.get(robot, 0) - 1)
            self._reported[robot] = offered
            self._put(robot, step_state(robot, request, response, stamp, skipped))
            count += 1
        return count

    def close(self) -> None:
        """Stop the thread (publishing what is pending), undeclare the publishers."""
        self._stop.set()
        self._thread.join(5.0)
        for publisher in self._publishers.values():
            try:
                publisher.undeclare()
            except Exception as exc:  # noqa: BLE001 - shutdown goes on
                log.debug("undeclaring a state publisher failed: %s", exc)

    def _run(self) -> None:
        period = 1.0 / self.options.rate_hz
        while not self._stop.wait(period):
            self.flush()
        self.flush()

    def _put(self, robot: str, state: pb.StepState) -> None:
        publisher = self._publishers.get(robot)
        try:
            if publisher is None:
                publisher = self._session.declare_publisher(state_key(robot, self.prefix),
                                                            encoding=self._encoding)
                self._publishers[robot] = publisher
            publisher.put(state.SerializeToString())
            self.published += 1
        except Exception as exc:  # noqa: BLE001 - a viewer's trouble never reaches the server
            log.debug("publishing a step state failed: %s", exc)
