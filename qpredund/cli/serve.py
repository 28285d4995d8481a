"""``qpredund serve``: the controller as a Zenoh service (see :mod:`qpredund.service`)."""

from __future__ import annotations

import argparse

DESCRIPTION = """\
Serve the controller over Zenoh. Key expressions (prefix configurable):
  <prefix>/solve                 raw mode: the request carries the Jacobians
  <prefix>/robots/<name>/solve   model mode: q and per-control-point references
  <prefix>/robots/<name>/info    RobotInfo of a served robot
  <prefix>/servers/<id>          liveliness token while the server is up (id: --server-id)
  <prefix>/state/<name>          with --publish-state: StepState of each solved step (rate-limited)
With no options: a peer listening on tcp/127.0.0.1:7447, scouting off, serving planar3
(the paper's unit 3-link arm) and panda. Logs go to stderr: one line per start, ready, stop, error.
SIGINT/SIGTERM stop it cleanly (exit 0)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "serve", help="serve the controller over Zenoh", description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", metavar="FILE", help="TOML service configuration "
                        "(robots, defaults, zenoh; see configs/serve.toml)")
    parser.add_argument("--listen", metavar="ENDPOINT", action="append", default=[],
                        help="Zenoh endpoint to listen on, repeatable (default tcp/127.0.0.1:7447)")
    parser.add_argument("--connect", metavar="ENDPOINT", action="append", default=[],
                        help="Zenoh endpoint to connect to, repeatable")
    parser.add_argument("--mode", choices=("peer", "client", "router"), help="Zenoh mode (default peer)")
    parser.add_argument("--zenoh-config", metavar="FILE",
                        help="standard Zenoh JSON5 configuration (TLS, auth, ACL, timeouts); "
                             "the options above override its endpoints and mode")
    parser.add_argument("--prefix", help="key-expression prefix (default qpredund)")
    parser.add_argument("--server-id", metavar="ID",
                        help="this replica's id, sent in every reply (SolveResponse.server_id) and "
                             "naming its liveliness token (default <hostname>-<pid>)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="solver threads (default: the number of cores)")
    parser.add_argument("--inline-budget-ms", type=float, metavar="MS",
                        help="solve a request on its queryable's thread when its expected "
                             "handler time is at most MS (default 2; 0 sends every request to "
                             "the workers)")
    parser.add_argument("--scout", action="store_true", default=None,
                        help="turn multicast scouting and gossip on (default off)")
    parser.add_argument("--publish-state", action="store_true",
                        help="publish each solved step (q, qd, status, task scale, active rows) "
                             "on <prefix>/state/<robot> for `qpredund view --connect`")
    parser.add_argument("--publish-rate", type=float, default=30.0, metavar="HZ",
                        help="most published states per second per robot (default 30)")
    parser.add_argument("--trace-stages", metavar="FILE",
                        help="a diagnostic: timestamps of every solve query through the server "
                             "(arrival, handler, reply, final), written to FILE as JSON on exit")
    parser.add_argument("--log-level", default="info", choices=("debug", "info", "warning", "error"),
                        help="stderr log level (debug logs every invalid request)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import logging
    import signal
    import sys

    logging.basicConfig(stream=sys.stderr, level=getattr(logging, args.log_level.upper()),
                        format="%(asctime)s qpredund serve %(levelname)s: %(message)s")
    log = logging.getLogger("qpredund.service")
    from ..errors import QpredundError
    from ..service import ServeConfig, Server, load_config

    try:
        config = load_config(args.config) if args.config else ServeConfig()
        config = config.with_overrides(listen=args.listen, connect=args.connect, mode=args.mode,
                                       zenoh_config=args.zenoh_config, prefix=args.prefix,
                                       workers=args.workers, scout=args.scout,
                                       inline_budget_ms=args.inline_budget_ms,
                                       server_id=args.server_id)
        from ..service.publish import PublishOptions
        publish = PublishOptions(rate_hz=args.publish_rate) if args.publish_state else None
        from ..service.trace import StageTrace
        trace = StageTrace(args.trace_stages) if args.trace_stages else None
        server = Server(config, publish, trace)
    except (QpredundError, ValueError, OSError) as exc:
        log.error("%s", exc)
        return 2
    stopped_by: list[str] = []

    def on_signal(signum, _frame) -> None:
        stopped_by.append(signal.Signals(signum).name)
        server.request_stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        server.start()
    except Exception as exc:  # noqa: BLE001 - zenoh.ZError on a busy port, a bad endpoint...
        log.error("cannot start: %s", exc)
        server.close("failed to start")
        return 1
    try:
        server.wait()
    finally:
        server.close(f"signal {stopped_by[0]}" if stopped_by else "stopped")
    return 0
