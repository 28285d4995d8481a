"""``qpredund bench``: step time, peers, scaling, the round trip and memory, measured in one run.

One module per benchmark, each with ``run(...) -> dict`` (its JSON section):

* :mod:`.stepping`  1. step time in process on the 7-DoF loop, against ``qpsolvers.solve_qp`` by
  hand and the numpy transcription of Eq. (21);
* :mod:`.peers`     2. Pink on the bundled Panda doing the same job;
* :mod:`.scaling`   3. planar arms of 3 to 60 links, every method, a plot;
* :mod:`.roundtrip` 4. ``qpredund serve`` against a bare Zenoh echo (:mod:`.echo`), throughput with
  concurrent clients (:mod:`.load`);
* :mod:`.stages`    4b. where a round trip's time goes: stamps through a traced server and a
  traced echo (pinned), against the echo in the same run; the handler hot and after an idle gap;
* ``control``       4c. the Rust client's model-mode control loop alone
  (:func:`.roundtrip.control_section`);
* :mod:`.handler`   4a. the server's request handler in process, raw and model mode, stage by
  stage (also part of 4; ``--only handler`` runs it without Zenoh);
* :mod:`.memory`    5. resident size of a server holding 100 warm sessions;
* :mod:`.restarts`  7. the gap in answers while a replica stops, crashes or is replaced (rolling
  restart), per topology;
* :mod:`.harvest`   8. the constrained ``harvest_panda`` step: the one QP (DAQP, ProxSuite) against
  the former LP+QP path (:mod:`.lexicographic`);
* :mod:`.report`    the markdown tables and the plots; :mod:`.profiles` the profiles of misses.

Statistics are medians and p99 over many repetitions after a warm-up (:mod:`.common`); ratios are
of medians. Nothing here asserts a time: a slow machine gives slow numbers, not a failure.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

SECTIONS = ("steps", "pink", "scaling", "roundtrip", "stages", "control", "memory",
            "pointcloud", "restarts", "harvest", "handler")


@dataclass(frozen=True)
class Plan:
    """How much of each benchmark to run."""

    steps: int            # steps of the 7-DoF sequence (benchmarks 1, 2)
    warmup: int
    rounds: int
    scaling_steps: int
    scaling_warmup: int
    rt_rounds: int
    rt_per_round: int
    rt_warmup: int
    clients: tuple[int, ...]
    throughput_s: float
    memory_sessions: int
    memory_steps: int
    rust: bool
    restart_rounds: int
    restart_topologies: tuple[str, ...]
    restart_after_s: float
    harvest_steps: int | None = None     # None: the whole scene

    @classmethod
    def of(cls, quick: bool) -> Plan:
        if quick:
            return cls(steps=40, warmup=10, rounds=2, scaling_steps=12, scaling_warmup=4,
                       rt_rounds=2, rt_per_round=10, rt_warmup=5, clients=(1, 2),
                       throughput_s=0.5, memory_sessions=100, memory_steps=1, rust=False,
                       restart_rounds=1, restart_topologies=("peer",), restart_after_s=1.0,
                       harvest_steps=60)
        return cls(steps=3000, warmup=300, rounds=10, scaling_steps=600, scaling_warmup=100,
                   rt_rounds=20, rt_per_round=100, rt_warmup=50, clients=(1, 2, 4),
                   throughput_s=5.0, memory_sessions=100, memory_steps=3, rust=True,
                   restart_rounds=3, restart_topologies=("peer", "client", "router"),
                   restart_after_s=2.0)


def _finite_or_none(value: Any) -> Any:
    """JSON without NaN/inf: they become ``null``."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    return value


def run(*, quick: bool = False, sections: Sequence[str] = SECTIONS, out_dir: str | None = None,
        profile: bool = False, rust: bool = True, build_rust: bool = False) -> dict[str, Any]:
    """Run the benchmarks of ``sections``; returns every figure, ratio and target as a dict."""
    import numpy as np  # noqa: F401  (BLAS loaded before the machine is described)

    from . import harvest, memory, peers, restarts, roundtrip, scaling, sequences, stepping
    from .common import machine, say

    plan = Plan.of(quick)
    started = time.time()
    results: dict[str, Any] = {"quick": quick, "plan": plan.__dict__, "machine": machine(),
                               "started_unix": started}
    targets: list[dict[str, Any]] = []
    panda = None
    if {"steps", "pink", "roundtrip", "stages", "memory", "handler"} & set(sections):
        say("building the 7-DoF control-loop sequence")
        panda = sequences.panda_sequence(plan.steps)

    def panda_sequence() -> sequences.ControlSequence:
        assert panda is not None  # built above for every section that runs on it
        return panda

    def section(key: str, label: str, body) -> None:
        """Run one benchmark; an exception is recorded (``error``) and the others still run."""
        say(label)
        try:
            results[key] = body()
        except Exception as exc:  # noqa: BLE001 - one broken section must not hide the others
            import traceback

            results[key] = {"error": f"{type(exc).__name__}: {exc}",
                            "traceback": traceback.format_exc()}
            return
        targets.extend(results[key].get("targets", []))

    if "steps" in sections:
        section("step_time", "1. step time",
                lambda: stepping.run(panda_sequence(), warmup=plan.warmup, rounds=plan.rounds))
    if "pink" in sections:
        section("pink", "2. Pink",
                lambda: peers.run(panda_sequence(), warmup=plan.warmup, rounds=plan.rounds))
    if "scaling" in sections:
        section("scaling", "3. scaling",
                lambda: scaling.run(steps=plan.scaling_steps, warmup=plan.scaling_warmup,
                                    rounds=max(1, plan.rounds // 2)))
    if "roundtrip" in sections:
        def round_trip() -> dict[str, Any]:
            binary, reason = roundtrip.find_rust_client()
            if binary is None and build_rust and rust and plan.rust:
                binary, reason = roundtrip.build_rust_client()
            if not (rust and plan.rust):
                reason = "--quick" if quick else "--no-rust"
            return roundtrip.run(
                panda_sequence(), rounds=plan.rt_rounds, per_round=plan.rt_per_round,
                warmup=plan.rt_warmup,
                rust_runs=rust and plan.rust, rust_binary=binary, rust_reason=reason,
                clients=plan.clients, duration=plan.throughput_s)
        section("round_trip", "4. round trip", round_trip)
    if "stages" in sections:
        def stage_breakdown() -> dict[str, Any]:
            from . import stages

            _, payloads = roundtrip.payloads_of(panda_sequence(), 200)
            return stages.run(panda_sequence(), payloads, rounds=plan.rt_rounds, per_round=plan.rt_per_round,
                              warmup=plan.rt_warmup, idle_count=60 if quick else 600)
        section("stages", "4b. round-trip stages", stage_breakdown)
    if "control" in sections:
        def control() -> dict[str, Any]:
            binary, reason = roundtrip.find_rust_client()
            if binary is None and build_rust and rust:
                binary, reason = roundtrip.build_rust_client()
            if binary is None or not (rust and plan.rust):
                return {"skipped": reason if binary is None else
                        ("--quick" if quick else "--no-rust")}
            return roundtrip.control_section(binary, steps=200 if quick else
                                             roundtrip.CONTROL_STEPS)
        section("control", "4c. the Rust model-mode control loop", control)
    if "handler" in sections and "roundtrip" not in sections:  # (4 runs it too)
        def in_process() -> dict[str, Any]:
            from . import handler
            from .roundtrip import payloads_of

            assert panda is not None  # built above for "handler"
            return handler.run(panda, payloads_of(panda, 200)[1],
                               count=max(1000, plan.rt_rounds * plan.rt_per_round),
                               warmup=max(100, plan.rt_warmup))
        section("handler", "4a. the request handler in process", in_process)
    if "memory" in sections:
        section("memory", "5. memory",
                lambda: memory.run(panda_sequence(), sessions=plan.memory_sessions,
                                   steps_per_session=plan.memory_steps))
    if "pointcloud" in sections:
        from . import pointcloud

        section("pointcloud", "6. point-cloud queries",
                lambda: pointcloud.run(rounds=20 if quick else 200, postures=3 if quick else 10))
    if "restarts" in sections:
        section("restarts", "7. restarts",
                lambda: restarts.run(plan.restart_topologies, rounds=plan.restart_rounds,
                                     after=plan.restart_after_s))
    if "harvest" in sections:
        section("harvest", "8. harvest_panda constrained step",
                lambda: harvest.run(steps=plan.harvest_steps, rounds=max(1, plan.rounds // 2)))
    results["targets"] = targets
    results["errors"] = {key: value["error"] for key, value in results.items()
                         if isinstance(value, dict) and "error" in value}
    if profile:
        results["profiles"] = _profiles(results, panda, out_dir)
    results["elapsed_s"] = time.time() - started
    results["machine"]["loadavg_at_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    return results


def _profiles(results: dict[str, Any], panda, out_dir: str | None) -> dict[str, Any]:
    """Profile the qpredund side of every missed in-process target (see :mod:`.profiles`)."""
    from . import peers, stepping
    from .common import say
    from .profiles import profile

    missed = [t for t in results.get("targets", []) if not t["met"]]
    functions: dict[str, Any] = {}
    for record in missed:
        method = record["what"].split(" <= ")[0]
        if method.startswith("controller/") and panda is not None:
            functions[method] = stepping.step_functions(panda)[method]
        elif method.startswith("qpredund/") and panda is not None:
            functions[method] = peers.QpredundStep(panda, method.split("/", 1)[1])
    profiles = {}
    steps = range(len(panda)) if panda is not None else range(0)
    for method, function in functions.items():
        say(f"profiling {method}")
        data = profile(function, steps, repeat=3 if len(steps) < 1000 else 1)
        if out_dir:
            os.makedirs(out_dir, exist_ok=True)
            path = os.path.join(out_dir, f"profile-{method.replace('/', '-')}.txt")
            with open(path, "w", encoding="utf-8") as sink:
                sink.write(f"# {method}: cProfile, {data['steps']} steps, sorted by cumulative\n")
                sink.write(data["cprofile_text"])
                sink.write("\n# pyinstrument\n")
                sink.write(data["pyinstrument_text"] or "")
            data["file"] = path
        data.pop("cprofile_text")
        data.pop("pyinstrument_text")
        profiles[method] = data
    return profiles


def write_json(results: dict[str, Any], path: str) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    with open(path, "w", encoding="utf-8") as sink:
        json.dump(_finite_or_none(results), sink, indent=1, sort_keys=False)
        sink.write("\n")
