"""A slow request beside a fast one on the same key: what a control loop feels.

One client process (:mod:`qpredund.bench.load`) sends :func:`slow_payload` (a raw request of
hundreds of joints and rows, tens of milliseconds to solve) in a closed loop to ``<prefix>/solve``;
meanwhile this process sends the 7-DoF control-loop requests of benchmark 1 to the same key
through :class:`qpredund.client.Client`, one at a time, and times them. The same requests alone,
just before, are the baseline. Run against ``qpredund serve`` (cheap requests solved on the
queryable's thread) and against ``qpredund serve --inline-budget-ms 0`` (every request through
the workers' queue, the previous design): with one queue, a fast request waits for the slow one
ahead of it.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from .common import Stats, ratio, time_call
from .procs import child_env


def slow_payload(dof: int = 120, rows: int = 1200, client_id: str = "slow") -> bytes:
    """A raw request far above the inline size: ``dof`` joints, a 64-row term, ``rows`` extra
    inequality rows (random, seeded, feasible at ``qd = 0``)."""
    from ..problem import Problem, Term
    from ..wire import request_from_problem

    rng = np.random.default_rng(7)
    problem = Problem([Term(rng.normal(size=(64, dof)), rng.normal(size=64) * 0.1, 0.3)],
                      rng.normal(size=(6, dof)), rng.normal(size=6) * 0.01,
                      qdot_min=-np.ones(dof), qdot_max=np.ones(dof),
                      inequality_matrix=rng.normal(size=(rows, dof)),
                      inequality_bound=np.full(rows, 5.0))
    return request_from_problem(problem, client_id=client_id).SerializeToString()


def _fast(client, problems: Sequence, count: int, until: float | None = None) -> list[float]:
    samples = []
    for i in range(count):
        if until is not None and time.monotonic() >= until:
            break
        elapsed, _response = time_call(lambda: client.solve(problems[i % len(problems)]))  # noqa: B023
        samples.append(elapsed)
    return samples


def run(endpoint: str, problems: Sequence, *, count: int, duration: float) -> dict[str, Any]:
    """Fast-client round trips alone and beside the slow loop, against the server at ``endpoint``."""
    from ..client import Client
    from ..service.keys import solve_key

    with tempfile.TemporaryDirectory(prefix="qpredund-bench-hol-") as folder:
        payload_file = os.path.join(folder, "slow.pickle")
        with open(payload_file, "wb") as sink:
            pickle.dump([slow_payload()], sink)
        with Client(connect=[endpoint], client_id="bench-fast", timeout=30.0) as client:
            _fast(client, problems, 20)  # warm
            alone = _fast(client, problems, count)
            slow = subprocess.Popen(
                [sys.executable, "-m", "qpredund.bench.load", "--connect", endpoint, "--key",
                 solve_key(), "--payloads", payload_file, "--duration", f"{duration:.3f}",
                 "--timeout", "60"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                stderr=subprocess.PIPE, text=True, env=child_env())
            assert slow.stdin is not None and slow.stdout is not None  # PIPE
            try:
                line = slow.stdout.readline()  # after one unmeasured slow request
                if line.strip() != "ready":
                    raise RuntimeError(f"slow client did not start: {line!r}")
                slow.stdin.write("go\n")
                slow.stdin.flush()
                started = time.monotonic()
                beside = _fast(client, problems, 100 * count, until=started + duration)
                stdout, _stderr = slow.communicate(timeout=duration + 120.0)
            finally:
                if slow.poll() is None:
                    slow.kill()
                    slow.wait()
    import json

    slow_stats = json.loads(stdout.strip().splitlines()[-1])
    alone_stats, beside_stats = Stats.of(alone), Stats.of(beside)
    return {
        "fast_alone_us": alone_stats.as_dict(),
        "fast_beside_slow_us": beside_stats.as_dict(),
        "slow": {k: slow_stats[k] for k in ("count", "errors", "p50_us", "p99_us")},
        "fast_per_slow_request": len(beside) / max(1, slow_stats["count"]),
        "ratios": {"fast p50 beside slow / alone": ratio(beside_stats.median_us,
                                                         alone_stats.median_us),
                   "fast p99 beside slow / alone": ratio(beside_stats.p99_us,
                                                         alone_stats.p99_us)},
    }
