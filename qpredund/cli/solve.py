"""``qpredund solve``: JSON-lines SolveRequests in, JSON-lines SolveResponses out."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator
from typing import IO

HELP = """\
Read one qpredund.v1.SolveRequest per line in the standard proto3 JSON mapping
(google.protobuf.json_format, e.g. {"eeJacobian": {"rows": 2, "cols": 3, "data": [...]},
"eeVelocity": [0.1, 0], "terms": [...], "qdotMax": [...], "method": "METHOD_CLOSED_FORM"}),
solve each in raw mode with one warm Controller per method/solver, and write one
qpredund.v1.SolveResponse per line, in order. A bad line gives a STATUS_INVALID_REQUEST response
naming the problem, and the run goes on. Blank lines are skipped. Exit code 0 unless the input
cannot be read.
"""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "solve", help="solve raw SolveRequests given as JSON lines",
        description=HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--input", "-i", default="-", metavar="FILE",
                        help="JSON-lines file of SolveRequests, '-' for stdin (default)")
    parser.add_argument("--output", "-o", default="-", metavar="FILE",
                        help="where to write the responses, '-' for stdout (default)")
    parser.add_argument("--pretty", action="store_true",
                        help="print a human-readable table instead of JSON lines")
    parser.set_defaults(func=run)


def _lines(stream: IO[str]) -> Iterator[tuple[int, str]]:
    for number, line in enumerate(stream, start=1):
        if line.strip():
            yield number, line


def run(args: argparse.Namespace) -> int:
    from ..dispatch import ControllerPool, solve_request
    from ..errors import InvalidRequest
    from ..wire import error_response, parse_json_request, response_to_json
    from .table import format_response_row, response_header

    # both closed in the `finally` below (unless they are stdin/stdout)
    source = sys.stdin if args.input == "-" else open(args.input, encoding="utf-8")  # noqa: SIM115
    sink = sys.stdout if args.output == "-" else open(args.output, "w", encoding="utf-8")  # noqa: SIM115
    pool = ControllerPool()
    try:
        if args.pretty:
            sink.write(response_header() + "\n")
        for number, line in _lines(source):
            try:
                request = parse_json_request(line)
            except InvalidRequest as exc:
                response = error_response(InvalidRequest(f"line {number}: {exc}"))
            else:
                response = solve_request(request, pool)
            if args.pretty:
                sink.write(format_response_row(number, response) + "\n")
            else:
                sink.write(response_to_json(response) + "\n")
            sink.flush()
    finally:
        if source is not sys.stdin:
            source.close()
        if sink is not sys.stdout:
            sink.close()
    return 0
