"""``qpredund view``: the browser viewer (replay a trace, or watch a running server)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..viewer.live import LiveView
    from ..viewer.replay import Replay

DESCRIPTION = """\
Show the arm, the obstacles (rigid brown, flexible translucent green), the end-effector path and
its target, each control point's reference velocity (magenta arrows) and the binding collision
rows (damper red, impact orange, with the clearance) in a web page on a local port.

  qpredund view --trace DIR/trace.json      replay a `qpredund simulate --out DIR` run:
                                            frame slider, play/pause, speed, loop
  qpredund view --connect ENDPOINT          live: the step states a `qpredund serve
                                            --publish-state` server publishes

Prints the page's URL on stdout, then serves until Ctrl-C (or --duration, or --exit-at-end).
Needs the viewer extra: pip install 'qpredund[viewer]'. Exit codes: 0 done, 1 viewer unavailable
or cannot listen, 2 invalid arguments or trace."""


def register(subparsers: argparse._SubParsersAction) -> None:
    from ..viewer import DEFAULT_HOST, DEFAULT_PORT

    parser = subparsers.add_parser(
        "view", help="browser viewer: replay a trace or watch a running server",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--trace", metavar="FILE",
                        help="a trace.json of `qpredund simulate --out DIR` (or DIR)")
    source.add_argument("--connect", metavar="ENDPOINT", action="append",
                        help="live mode: Zenoh endpoint of the server, repeatable")
    parser.add_argument("--host", default=DEFAULT_HOST,
                        help=f"address the page is served on (default {DEFAULT_HOST})")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT,
                        help=f"TCP port of the page (default {DEFAULT_PORT})")
    parser.add_argument("--play", action="store_true", help="replay: start playing at once")
    parser.add_argument("--speed", type=float, default=1.0, help="replay: speed (default 1)")
    parser.add_argument("--loop", action="store_true", help="replay: start over at the end")
    parser.add_argument("--exit-at-end", action="store_true",
                        help="replay: exit once the last frame has been shown (implies --play)")
    parser.add_argument("--scenario", metavar="NAME|FILE",
                        help="live: the scene to draw (robot, obstacles, path; default: the "
                             "robot named by the step states, bundled robots only)")
    parser.add_argument("--robot", metavar="NAME",
                        help="live: only this served robot's states (default: every robot's)")
    parser.add_argument("--prefix", default=None, help="live: key-expression prefix")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="exit after S seconds (default: run until Ctrl-C)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import signal
    import sys
    import threading
    import time

    from ..errors import QpredundError
    from ..viewer import ViewerUnavailable, server_url, start_server

    if args.speed <= 0:
        print(f"qpredund view: --speed: must be > 0, got {args.speed}", file=sys.stderr)
        return 2
    try:
        if args.trace:
            from ..viewer.recording import load_recording
            recording = load_recording(args.trace)
        else:
            from ..viewer.live import LiveOptions
            live_options = LiveOptions.from_arguments(args.connect, args.prefix, args.scenario,
                                                      args.robot)
    except QpredundError as exc:
        print(f"qpredund view: {exc}", file=sys.stderr)
        return 2
    try:
        server = start_server(args.host, args.port)
    except ViewerUnavailable as exc:
        print(f"qpredund view: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"qpredund view: cannot listen on {args.host}:{args.port} ({exc})", file=sys.stderr)
        return 1
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    player: Replay | LiveView | None = None
    try:
        if args.trace:
            from ..viewer.replay import Replay
            player = Replay(server, recording, speed=args.speed, loop=args.loop,
                            play=args.play or args.exit_at_end)
        else:
            from ..viewer.live import LiveView
            player = LiveView(server, live_options)
        print(server_url(server), flush=True)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        while not stop.wait(0.1):
            if deadline is not None and time.monotonic() > deadline:
                break
            if (args.trace and args.exit_at_end and isinstance(player, Replay)
                    and player.frame >= player.last_frame):
                print(f"replayed {player.last_frame + 1} states", file=sys.stderr)
                break
    except QpredundError as exc:
        print(f"qpredund view: {exc}", file=sys.stderr)
        return 2
    finally:
        if player is not None:
            player.close()
        server.stop()
    return 0
