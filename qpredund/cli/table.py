"""The rows of ``qpredund solve --pretty``: one tab-separated line per reply (no register(): not a
subcommand). The experiments' tables are :mod:`qpredund.experiments.table`."""

from __future__ import annotations

from .._generated.qpredund.v1 import controller_pb2 as pb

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
