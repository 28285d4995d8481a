"""Plain-text tables of the experiments' rows, and the cells they share."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any


def format_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """Left-aligned text columns (no trailing blanks), floats with 4 significant digits."""
    def cell(value: object) -> str:
        if isinstance(value, float):
            return f"{value:.4g}"
        return "" if value is None else str(value)
    text = [[cell(v) for v in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in text)) if text else len(h)
              for i, h in enumerate(headers)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths)).rstrip(),
             "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in text]
    return "\n".join(lines)


def number_cell(value: float | None, pattern: str, scale: float = 1.0) -> str:
    """``value * scale`` formatted by ``pattern``; ``-`` for a metric that has no value (``None``,
    or not finite)."""
    return "-" if value is None or not math.isfinite(value) else pattern.format(value * scale)


def path_cells(r: dict[str, Any]) -> tuple[str, str, str]:
    """The table cells of the path metrics: time-lag error, distance from the path (mm), and the
    run's duration (s; ``!`` when it was stopped before its path was done)."""
    done = "" if r["path_done"] else "!"
    return (f"{r['max_time_lag_error_m'] * 1e3:.3f}", f"{r['max_path_distance_m'] * 1e3:.3f}",
            f"{r['duration_s']:.2f}{done}")
