"""``qpredund client``: send one request to a running server and print the reply, for debugging."""

from __future__ import annotations

import argparse

DESCRIPTION = """\
Send one SolveRequest (proto3 JSON, as `qpredund solve` reads) to a server and print the reply as
JSON. With --robot the request goes to the model-mode key <prefix>/robots/<name>/solve (and its
`robot` field is set); otherwise to the raw-mode key <prefix>/solve. --info prints the robot's
RobotInfo instead; --servers lists the servers' liveliness tokens; --worlds lists, per server,
each world it holds (stamp, seq, age since it received it on its own clock, obstacle count,
messages accepted, dropped as not newer, and refused) and its totals.
Exit codes: 0 a normal reply (whatever its status), 1 an error reply (printed as JSON),
2 no reply (timeout, no server) or a bad request file."""

EXAMPLE = ('example: qpredund client --robot planar3 --request '
           '\'{"q": [3.14159, -1.5708, 0], "eeVelocity": [0.1, 0], '
           '"terms": [{"point": "link1", "velocity": [-0.02, 0], "weight": 1}]}\'')


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "client", help="send one request to a server (debugging)", description=DESCRIPTION,
        epilog=EXAMPLE, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--connect", metavar="ENDPOINT", action="append", default=[],
                        help="server or router endpoint, repeatable (default tcp/127.0.0.1:7447)")
    parser.add_argument("--prefix", default="qpredund", help="key-expression prefix")
    parser.add_argument("--timeout", type=float, default=2.0, help="seconds to wait for a reply")
    parser.add_argument("--zenoh-config", metavar="FILE", help="Zenoh JSON5 configuration")
    parser.add_argument("--robot", metavar="NAME", help="model mode: the served robot's name")
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--request", metavar="JSON|-", help="the SolveRequest as JSON, or - for stdin")
    what.add_argument("--info", action="store_true", help="print the RobotInfo of --robot")
    what.add_argument("--servers", action="store_true", help="list the servers that are up")
    what.add_argument("--worlds", action="store_true",
                      help="list the worlds each server holds, with their counters")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    from google.protobuf import json_format

    from ..client import Client, ClientError, ServiceError
    from ..errors import InvalidRequest
    from ..wire import parse_json_request

    def show(message) -> None:
        print(json_format.MessageToJson(message, indent=2))

    if args.info and not args.robot:
        print("qpredund client: --info needs --robot NAME", file=sys.stderr)
        return 2
    request = None
    if args.request is not None:
        text = sys.stdin.read() if args.request == "-" else args.request
        try:
            request = parse_json_request(text)
        except InvalidRequest as exc:
            print(f"qpredund client: {exc}", file=sys.stderr)
            return 2
        if args.robot:
            request.robot = args.robot
    try:
        with Client(connect=args.connect or None, prefix=args.prefix, timeout=args.timeout,
                    zenoh_config_file=args.zenoh_config) as client:
            if args.servers:
                print(json.dumps(client.servers()))
            elif args.worlds:
                print(worlds_table(client.worlds()))
            elif args.info:
                show(client.info(args.robot))
            else:
                assert request is not None  # one of --request, --info, --servers is required
                show(client.solve(request))
    except ServiceError as exc:
        show(exc.response)
        return 1
    except ClientError as exc:
        print(f"qpredund client: {exc}", file=sys.stderr)
        return 2
    return 0


def worlds_table(infos) -> str:
    """``WorldsInfo`` replies as text: per server its totals, then one line per world name."""
    if not infos:
        return "no server answered"
    lines = []
    for info in infos:
        lines.append(f"server {info.server_id}: {info.received} received, {info.accepted} accepted,"
                     f" {info.dropped} dropped, {info.refused} refused (max_age {info.max_age:g} s,"
                     f" skew {info.skew:g} s)")
        if not info.worlds:
            lines.append("  no world received")
            continue
        lines.append(f"  {'world':<16} {'stamp (s)':>17} {'age (s)':>9} {'seq':>8} "
                     f"{'obstacles':>9} {'accepted':>8} {'dropped':>8} {'refused':>8}  state")
        for world in info.worlds:
            held = world.accepted > 0  # else stamp, age and seq describe no world
            stamp, age = (f"{world.stamp:.6f}", f"{world.age:.3f}") if held else ("-", "-")
            lines.append(
                f"  {world.name:<16} {stamp:>17} {age:>9} {world.seq if held else '-':>8} "
                f"{world.obstacles:>9} {world.accepted:>8} {world.dropped:>8} "
                f"{world.refused:>8}  {'usable' if world.usable else world.error}")
    return "\n".join(lines)
