"""Per-query timestamps through the server (``qpredund serve --trace-stages FILE``): a diagnostic.

Each solve query gets one record of :data:`FIELDS`, times in ns of ``time.perf_counter_ns``
(``CLOCK_MONOTONIC`` on Linux: one clock for every process of the machine, so a client's own
send and receive times line up with the server's):

* ``arrived``: the solve callback starts (the query is in Python);
* ``handler_start`` / ``handler_end``: :meth:`~qpredund.service.handlers.RequestHandler.solve`
  (parse, problem, Controller, response message), on whichever thread solves it; the gap from
  ``arrived`` is the hand-over (none inline, the queue and a thread switch for a worker);
* ``replied``: ``query.reply`` returned (the reply bytes are serialised and with Zenoh);
* ``finalized``: the query is finalised (``with query:`` left: the final message sent);
* ``handler_cpu_ns``: the handler's CPU time on its thread (``time.thread_time_ns``);
* ``inline``: 1 when solved on the queryable's own thread, 0 on a worker.

The records are kept in memory (the last :data:`CAPACITY`) and written as JSON when the server
closes. Off by default; when off, the request path only tests ``is None``.
"""

from __future__ import annotations

import json
from collections import deque
from pathlib import Path

FIELDS = ("arrived", "handler_start", "handler_end", "replied", "finalized", "handler_cpu_ns",
          "inline")
#: Records kept (a deque: the oldest are dropped), ~100 bytes each.
CAPACITY = 200_000


class StageTrace:
    """The records of one server run; ``add`` is called from any serving thread (deque appends
    are atomic in CPython)."""

    def __init__(self, path: str | Path, capacity: int = CAPACITY) -> None:
        self.path = Path(path)
        self.records: deque[tuple[int, ...]] = deque(maxlen=capacity)

    def add(self, record: tuple[int, ...]) -> None:
        self.records.append(record)

    def write(self) -> None:
        """``{"fields": FIELDS, "records": [...]}`` to :attr:`path`."""
        self.path.write_text(json.dumps({"fields": FIELDS, "records": list(self.records)}))


def read(path: str | Path) -> list[dict[str, int]]:
    """The records of a trace file, as dicts of :data:`FIELDS` (or the echo's own fields)."""
    data = json.loads(Path(path).read_text())
    fields = data["fields"]
    return [dict(zip(fields, record)) for record in data["records"]]
