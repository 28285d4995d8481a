"""``qpredund serve --publish-state``: each solved step as a ``StepState`` on
``<prefix>/state/<robot>`` (``<prefix>/state/raw`` for raw mode), for viewers.

The request path never waits for it. After a worker has sent its reply it calls
:meth:`StatePublisher.offer`, which puts ``(robot, request bytes, response)`` on a bounded queue
without blocking; when the queue is full the state is dropped (counted in ``dropped``). One
publisher thread does everything else: it parses the request again (only here: the worker does not
pay for it), keeps the latest state per ``(robot, client_id)`` and publishes those at most
``rate_hz`` times per second (the states in between are counted in ``StepState.skipped``). A viewer
at 30 Hz sees the arm move smoothly while a 1 kHz control loop is served at full speed.
"""

from __future__ import annotations

import logging
import queue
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
    """``rate_hz``: most states per second per (robot, client); ``queue_size``: most states
    waiting for the publisher thread before new ones are dropped."""

    rate_hz: float = 30.0
    queue_size: int = 1024

    def __post_init__(self) -> None:
        if not (self.rate_hz > 0 and self.rate_hz <= 1000):
            raise QpredundError(f"publish rate: expected 0 < rate <= 1000 Hz, got {self.rate_hz!r}")
        if self.queue_size < 1:
            raise QpredundError(f"publish queue size: expected >= 1, got {self.queue_size!r}")


def step_state(robot: str, request: pb.SolveRequest, response: pb.SolveResponse,
               stamp: float, skipped: int = 0) -> pb.StepState:
    """The ``StepState`` of one solved request and its reply."""
    state = pb.StepState(robot=robot, client_id=request.client_id, seq=request.seq, stamp=stamp,
                         q=request.q, qdot=response.qdot, status=response.status,
                         task_scale=response.task_scale,
                         active_constraints=response.active_constraints,
                         active_bounds=response.active_bounds, ee_velocity=request.ee_velocity,
                         obstacles=request.obstacles, skipped=skipped,
                         solve_time_us=response.solve_time_us)
    for term in request.terms:
        state.references.add(point=term.point, velocity=term.velocity, weight=term.weight)
    return state


class StatePublisher:
    """The publisher thread and its queue (see the module docstring)."""

    def __init__(self, session: Any, prefix: str, options: PublishOptions) -> None:
        import zenoh

        self.options = options
        self.prefix = prefix
        self.published = 0
        self.dropped = 0                 # offered while the queue was full
        self._session = session
        self._encoding = zenoh.Encoding(STATE_ENCODING)
        self._queue: queue.Queue = queue.Queue(maxsize=options.queue_size)
        self._publishers: dict[str, Any] = {}
        self._thread = threading.Thread(target=self._run, name="qpredund-publish", daemon=True)

    def start(self) -> "StatePublisher":
        self._thread.start()
        return self

    def offer(self, robot: str, payload: bytes, response: pb.SolveResponse) -> None:
        """Hand one solved step over (never blocks; drops it when the queue is full)."""
        try:
            self._queue.put_nowait((robot, payload, response, time.time()))
        except queue.Full:
            self.dropped += 1

    def close(self) -> None:
        """Publish what is pending, stop the thread, undeclare the publishers."""
        try:
            self._queue.put(None, timeout=1.0)
        except queue.Full:
            pass
        self._thread.join(5.0)
        for publisher in self._publishers.values():
            try:
                publisher.undeclare()
            except Exception as exc:  # noqa: BLE001 - shutdown goes on
                log.debug("undeclaring a state publisher failed: %s", exc)

    def _run(self) -> None:
        period = 1.0 / self.options.rate_hz
        pending: dict[tuple[str, str], tuple[pb.StepState, int]] = {}
        next_publish = time.monotonic()
        running = True
        while running:
            timeout = max(0.0, next_publish - time.monotonic()) if pending else 0.5
            try:
                item = self._queue.get(timeout=timeout)
            except queue.Empty:
                item = ()
            if item is None:
                running = False
            elif item:
                robot, payload, response, stamp = item
                try:
                    request = pb.SolveRequest.FromString(payload)
                except Exception:  # noqa: BLE001 - the worker already answered it
                    continue
                key = (robot, request.client_id)
                skipped = pending[key][1] + 1 if key in pending else 0
                pending[key] = (step_state(robot, request, response, stamp, skipped), skipped)
            if pending and (not running or time.monotonic() >= next_publish):
                for (robot, _), (state, _) in pending.items():
                    self._put(robot, state)
                pending.clear()
                next_publish = time.monotonic() + period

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
