"""What every benchmark shares: statistics of timed samples, progress, the machine's description.

Times are measured with :func:`time.perf_counter_ns` around one call and reported in microseconds.
A :class:`Stats` keeps the median, p99, max and mean of the samples after the warm-up (the warm-up
is never part of the samples). Progress goes to stderr only when stderr is a terminal.
"""

from __future__ import annotations

import itertools
import math
import os
import platform
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Stats:
    """Summary of timed samples, microseconds."""

    n: int
    median_us: float
    p99_us: float
    max_us: float
    mean_us: float
    min_us: float

    @classmethod
    def of(cls, samples_us: Sequence[float]) -> Stats:
        values = np.asarray(samples_us, dtype=np.float64)
        if values.size == 0:
            raise ValueError("no samples")
        return cls(n=int(values.size), median_us=float(np.median(values)),
                   p99_us=float(np.percentile(values, 99)), max_us=float(values.max()),
                   mean_us=float(values.mean()), min_us=float(values.min()))

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def ratio(numerator: float, denominator: float) -> float:
    """``numerator / denominator`` (``nan`` when the denominator is not a positive number)."""
    if not (denominator > 0.0) or not math.isfinite(denominator):
        return float("nan")
    return float(numerator / denominator)


def target(value: float, limit: float, what: str) -> dict[str, Any]:
    """A target record: ``value <= limit`` is met."""
    return {"what": what, "ratio": value, "limit": limit,
            "met": bool(math.isfinite(value) and value <= limit)}


class Progress:
    """A tqdm bar on a terminal (stderr), nothing otherwise."""

    def __init__(self, total: int, label: str, enabled: bool | None = None) -> None:
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._bar = None
        if self.enabled and total > 0:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=label, leave=False, file=sys.stderr,
                             dynamic_ncols=True)

    def update(self, count: int = 1) -> None:
        if self._bar is not None:
            self._bar.update(count)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def say(message: str) -> None:
    """A progress line on stderr, only on a terminal."""
    if sys.stderr.isatty():
        print(message, file=sys.stderr, flush=True)


def interleaved(methods: Sequence[str], steps: int, rounds: int) -> Iterator[tuple[str, range]]:
    """``(method, step range)`` blocks: the steps cut into ``rounds`` chunks, every method per chunk.

    Interleaving spreads the machine's slow moments (another process, frequency changes) over every
    method instead of landing on whichever ran then.
    """
    rounds = max(1, min(rounds, steps))
    edges = np.linspace(0, steps, rounds + 1).astype(int)
    for start, stop in itertools.pairwise(edges):
        for method in methods:
            yield method, range(int(start), int(stop))


def time_call(function: Callable[[], Any]) -> tuple[float, Any]:
    """``(elapsed microseconds, return value)`` of one call."""
    started = time.perf_counter_ns()
    value = function()
    return (time.perf_counter_ns() - started) * 1e-3, value


def blas_info() -> list[dict[str, Any]]:
    """The BLAS/LAPACK libraries loaded (threadpoolctl), with the kernel ("architecture") in use."""
    try:
        import threadpoolctl
    except ImportError:
        return [{"error": "threadpoolctl is not installed (pip install 'qpredund[bench]')"}]
    import scipy.linalg  # noqa: F401  (loads scipy's own BLAS too)

    keep = ("user_api", "internal_api", "prefix", "version", "architecture", "num_threads",
            "threading_layer")
    return [{key: info.get(key) for key in keep} for info in threadpoolctl.threadpool_info()]


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def package_versions(names: Iterable[str]) -> dict[str, str | None]:
    from importlib import metadata

    versions: dict[str, str | None] = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def machine() -> dict[str, Any]:
    """The machine and software a run was measured on."""
    return {
        "nproc": os.cpu_count(),
        "affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "cpu_model": cpu_model(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "packages": package_versions(["qpredund", "numpy", "scipy", "osqp", "proxsuite", "qpsolvers",
                                      "pin", "pin-pink", "eclipse-zenoh", "protobuf"]),
        "blas": blas_info(),
        "loadavg_at_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "env": {name: os.environ.get(name) for name in
                ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "OPENBLAS_NUM_THREADS",
                 "OMP_NUM_THREADS")},
    }
