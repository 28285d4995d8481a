"""A bare Zenoh echo queryable: the round-trip baseline of ``qpredund bench``.

``python -m qpredund.bench.echo --listen tcp/127.0.0.1:PORT [--key qpredund/solve]`` opens a Zenoh
peer with the server's configuration (same mode, listen endpoint, scouting off) and answers every
query on the key with its own payload, from the callback, finalising the query (``with query:``).
It prints ``echo ready`` on stderr and stops cleanly on SIGTERM/SIGINT.

``--via-thread`` (a diagnostic, not the baseline) hands each query to one worker thread through a
``queue.SimpleQueue`` and replies from there, as ``qpredund serve`` does: the difference to the bare
echo is the cost of that hand-over.

``--trace FILE`` (a diagnostic) keeps ``perf_counter_ns`` stamps of every query (``arrived``,
``replied``, ``finalized``, as the server's ``--trace-stages``) and writes them to FILE on exit.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m qpredund.bench.echo", description=__doc__)
    parser.add_argument("--listen", action="append", required=True, metavar="ENDPOINT")
    parser.add_argument("--key", default="qpredund/solve")
    parser.add_argument("--via-thread", action="store_true",
                        help="reply from a worker thread fed by a queue (as the server does)")
    parser.add_argument("--trace", metavar="FILE", help="write per-query timestamps to FILE")
    args = parser.parse_args(argv)

    import zenoh

    from ..service.config import zenoh_config

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    session = zenoh.open(zenoh_config(mode="peer", listen=args.listen, scout=False))
    key = args.key

    records: list[tuple[int, int, int]] = []
    clock = time.perf_counter_ns

    def reply(query) -> None:
        with query:
            payload = query.payload
            query.reply(key, b"" if payload is None else payload.to_bytes())

    def traced(query) -> None:  # the same, with timestamps
        arrived = clock()
        with query:
            payload = query.payload
            query.reply(key, b"" if payload is None else payload.to_bytes())
            replied = clock()
        records.append((arrived, replied, clock()))

    echo = traced if args.trace else reply

    if args.via_thread:
        import queue

        pending: queue.SimpleQueue = queue.SimpleQueue()

        def work() -> None:
            while True:
                query = pending.get()
                if query is None:
                    return
                echo(query)

        worker = threading.Thread(target=work, daemon=True)
        worker.start()
        queryable = session.declare_queryable(key, pending.put, complete=True)
    else:
        queryable = session.declare_queryable(key, echo, complete=True)
    print(f"echo ready on {','.join(args.listen)} key {key}", file=sys.stderr, flush=True)
    while not stop.wait(0.5):
        pass
    queryable.undeclare()
    session.close()
    if args.trace:
        with open(args.trace, "w", encoding="utf-8") as sink:
            json.dump({"fields": ["arrived", "replied", "finalized"], "records": records}, sink)
    return 0


if __name__ == "__main__":
    sys.exit(main())
