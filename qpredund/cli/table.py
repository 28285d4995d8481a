"""Plain-text tables for the command line (no register(): not a subcommand)."""

from __future__ import annotations

from collections.abc import Sequence

from .._generated.qpredund.v1 import controller_pb2 as pb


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


_RESPONSE_HEADERS = ("line", "seq", "status", "task_scale", "ee_residual", "cost", "solve_us",
                     "active", "qdot")


def response_header() -> str:
    return "\t".join(_RESPONSE_HEADERS)


def format_response_row(number: int, response: pb.SolveResponse) -> str:
    qdot = "[" + ", ".join(f"{v:.6g}" for v in response.qdot) + "]"
    fields = (str(number), str(response.seq), pb.Status.Name(response.status),
              f"{response.task_scale:.6g}", f"{response.ee_residual:.3g}", f"{response.cost:.6g}",
              f"{response.solve_time_us:.1f}", str(list(response.active_bounds)),
              qdot if response.qdot else response.message)
    return "\t".join(fields)
