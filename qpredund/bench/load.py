"""One closed-loop client process of the throughput benchmark.

``python -m qpredund.bench.load --connect EP --key KEY --payloads FILE --client-id ID
--duration S [--check]`` opens a Zenoh session (client mode, scouting off), sends one unmeasured
query, prints ``ready`` and waits for a line on stdin (so that every client of a run starts
together), then sends the payloads of FILE in turn, one query at a time, for ``S`` seconds, and
prints one JSON line: completed requests, errors, elapsed time and the round-trip percentiles. With
``--client-id`` every payload (a ``SolveRequest``) gets that ``client_id`` (its own warm session on the
server); ``--check`` decodes each reply as a ``SolveResponse`` and counts non-OK statuses as errors.
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m qpredund.bench.load", description=__doc__)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--key", required=True)
    parser.add_argument("--payloads", required=True)
    parser.add_argument("--client-id", default="")
    parser.add_argument("--duration", type=float, required=True)
    parser.add_argument("--timeout", type=float, default=5.0)
    parser.add_argument("--check", action="store_true")
    parser.add_argument("--max-requests", type=int, default=1_000_000)
    args = parser.parse_args(argv)

    import numpy as np
    import zenoh

    from .._generated.qpredund.v1 import controller_pb2 as pb
    from ..service.config import zenoh_config

    with open(args.payloads, "rb") as source:
        payloads = pickle.load(source)
    if args.client_id:
        rewritten = []
        for payload in payloads:
            request = pb.SolveRequest()
            request.ParseFromString(payload)
            request.client_id = args.client_id
            rewritten.append(request.SerializeToString())
        payloads = rewritten
    session = zenoh.open(zenoh_config(mode="client", connect=[args.connect], scout=False))
    querier = session.declare_querier(args.key, timeout=args.timeout)
    ok_statuses = (pb.STATUS_OK, pb.STATUS_SCALED)
    # One unmeasured query opens the route before the common start.
    list(querier.get(payload=payloads[0]))
    print("ready", flush=True)
    sys.stdin.readline()
    started = time.perf_counter()
    deadline = started + args.duration
    count = errors = 0
    rtts = []
    while count < args.max_requests:
        t0 = time.perf_counter()
        if t0 >= deadline:
            break
        body = None
        for reply in querier.get(payload=payloads[count % len(payloads)]):
            if reply.ok is not None:
                body = reply.ok.payload.to_bytes()
        rtts.append((time.perf_counter() - t0) * 1e6)
        count += 1
        if body is None:
            errors += 1
        elif args.check:
            response = pb.SolveResponse()
            response.ParseFromString(body)
            if response.status not in ok_statuses:
                errors += 1
    elapsed = time.perf_counter() - started
    querier.undeclare()
    session.close()
    values = np.asarray(rtts) if rtts else np.zeros(1)
    print(json.dumps({"count": count, "errors": errors, "elapsed_s": elapsed,
                      "p50_us": float(np.median(values)), "p99_us": float(np.percentile(values, 99)),
                      "max_us": float(values.max())}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
