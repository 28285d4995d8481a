"""Where the server solves a query: on the queryable's own thread, or on a worker.

Zenoh-python runs each queryable's Python callback on a thread of its own, fed by a channel, one
query after the other. A request that is cheap (a 7-DoF control step: a few hundred
microseconds) is solved right there: a hand-over to a worker thread would cost a queue and a
thread switch, and buys nothing, since Python threads do not run Python in parallel. A request
that is expensive (hundreds of DoF, thousands of rows, many obstacles) goes to the workers, so
that the queries queued behind it on the same key are not held up: head-of-line blocking on a key
is bounded by :data:`INLINE_BUDGET_S` per inline request ahead in the channel.

What is cheap is learned per key and payload size class (the bit length of the payload size:
sizes within a factor of two share a class): :class:`CostModel` keeps the median of the last
:data:`WINDOW` handler times of each class, measured on whichever thread solved it as that
thread's CPU time (a wall-clock time would count the waits for the GIL while a worker solves a
large request, and send cheap requests to the workers exactly when they should stay inline). A
class starts with two virtual samples: cheap (0) when its payload is at most
:data:`INLINE_MAX_BYTES`, expensive (infinite) otherwise; so one outlier (the first solve of a
size, which sets a solver up, or a garbage collection) does not move a class, two in a row do.
"""

from __future__ import annotations

import math
from collections import deque

#: Requests expected to take at most this long in the handler are solved inline, s (the
#: default of ``ServeConfig.inline_budget_ms``).
INLINE_BUDGET_S = 2e-3
#: Until measured, a payload up to this size is expected to be cheap, bytes (a 7-DoF raw request
#: with five terms is ~2 KiB; a 60-DoF one ~20 KiB).
INLINE_MAX_BYTES = 32 * 1024
#: Handler times kept per class (the median decides).
WINDOW = 5
#: The interpreter's thread switch interval while serving, s (Python's default is 5 ms): a
#: queryable thread waiting for the GIL while a worker solves a large request gets it within
#: this time instead of 5 ms.
SWITCH_INTERVAL_S = 2.5e-4


class CostModel:
    """Expected handler time per ``(key, payload size class)``, s; see the module docstring.

    Shared by the queryable threads and the workers without a lock: a lost sample is harmless,
    and appending to a deque and reading one dict entry are atomic in CPython.
    """

    def __init__(self, budget_s: float = INLINE_BUDGET_S,
                 max_inline_bytes: int = INLINE_MAX_BYTES) -> None:
        """``budget_s`` 0: nothing is solved inline."""
        self.budget_s = budget_s
        self.max_inline_bytes = max_inline_bytes
        self._samples: dict[tuple[str, int], deque[float]] = {}

    def inline(self, key: str, size: int) -> bool:
        """True when a payload of ``size`` bytes on ``key`` is expected to be cheap."""
        if self.budget_s <= 0.0:
            return False
        return self.expected(key, size) <= self.budget_s

    def record(self, key: str, size: int, seconds: float) -> None:
        """Note that a payload of ``size`` bytes on ``key`` took ``seconds`` in the handler."""
        self._window(key, size).append(seconds)

    def expected(self, key: str, size: int) -> float:
        """The median of the class's recent handler times, s (``inf``: expensive)."""
        ordered = sorted(self._window(key, size))
        return ordered[len(ordered) // 2]

    def _window(self, key: str, size: int) -> deque[float]:
        slot = (key, size.bit_length())
        window = self._samples.get(slot)
        if window is None:
            prior = 0.0 if size <= self.max_inline_bytes else math.inf
            window = self._samples.setdefault(slot, deque((prior, prior), maxlen=WINDOW))
        return window
