"""Where the server solves a query: on the queryable's own thread, or on a worker.

Zenoh-python runs each queryable's Python callback on a thread of its own, fed by a channel, one
query after the other. A request that is cheap (a 7-DoF control step: a few hundred
microseconds) is solved right there: a hand-over to a worker thread would cost a queue and a
thread switch, and buys nothing, since Python threads do not run Python in parallel. A request
that is expensive (hundreds of DoF, thousands of rows, many obstacles) goes to the workers, so
that the queries queued behind it on the same key are not held up: head-of-line blocking on a key
is bounded by :data:`INLINE_BUDGET_S` per inline request ahead in the channel.

What is cheap is learned per key and payload size class (the bit length of the payload size:
sizes within a factor of two share a class): :class:`CostModel` keeps a moving average of the
handler time of each class, measured on whichever thread solved it as that thread's CPU time (a
wall-clock time would count the waits for the GIL while a worker solves a large request, and
send cheap requests to the workers exactly when they should stay inline). A class not seen yet is
cheap when its payload is at most :data:`INLINE_MAX_BYTES`.
"""

from __future__ import annotations

#: Requests expected to take at most this long in the handler are solved inline, s (the
#: default of ``ServeConfig.inline_budget_ms``).
INLINE_BUDGET_S = 2e-3
#: Until measured, a payload up to this size is expected to be cheap, bytes (a 7-DoF raw request
#: with five terms is ~2 KiB; a 60-DoF one ~20 KiB).
INLINE_MAX_BYTES = 32 * 1024
#: Weight of the newest sample in the moving average.
SMOOTHING = 0.25
#: The interpreter's thread switch interval while serving, s (Python's default is 5 ms): a
#: queryable thread waiting for the GIL while a worker solves a large request gets it within
#: this time instead of 5 ms.
SWITCH_INTERVAL_S = 2.5e-4


class CostModel:
    """Expected handler time per ``(key, payload size class)``, s; see the module docstring.

    Shared by the queryable threads and the workers without a lock: a lost update of a moving
    average is harmless, and reading and writing one dict entry is atomic in CPython.
    """

    def __init__(self, budget_s: float = INLINE_BUDGET_S,
                 max_inline_bytes: int = INLINE_MAX_BYTES) -> None:
        """``budget_s`` 0: nothing is solved inline."""
        self.budget_s = budget_s
        self.max_inline_bytes = max_inline_bytes
        self._average: dict[tuple[str, int], float] = {}

    def inline(self, key: str, size: int) -> bool:
        """True when a payload of ``size`` bytes on ``key`` is expected to be cheap."""
        if self.budget_s <= 0.0:
            return False
        expected = self._average.get((key, size.bit_length()))
        if expected is None:
            return size <= self.max_inline_bytes
        return expected <= self.budget_s

    def record(self, key: str, size: int, seconds: float) -> None:
        """Note that a payload of ``size`` bytes on ``key`` took ``seconds`` in the handler."""
        slot = (key, size.bit_length())
        previous = self._average.get(slot)
        self._average[slot] = (seconds if previous is None
                               else previous + SMOOTHING * (seconds - previous))

    def expected(self, key: str, size: int) -> float | None:
        """The moving average for the class of ``size`` on ``key`` (``None``: not seen yet)."""
        return self._average.get((key, size.bit_length()))
