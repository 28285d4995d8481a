"""``qpredund client``: send one request to a running server and print the reply, for debugging."""

from __future__ import annotations

import argparse

DESCRIPTION = """\
Send one SolveRequest (proto3 JSON, as `qpredund solve` reads) to a server and print the reply as
JSON. With --robot the request goes to the model-mode key <prefix>/robots/<name>/solve (and its
`robot` field is set); otherwise to the raw-mode key <prefix>/solve. --info prints the robot's
RobotInfo instead; --servers lists the servers' liveliness tokens.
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
