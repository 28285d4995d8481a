"""Benchmark 4: the round trip through ``qpredund serve`` against a bare Zenoh echo, and throughput.

Two processes on free loopback ports, scouting off, stopped by their PIDs: ``qpredund serve`` and the
echo queryable of :mod:`qpredund.bench.echo` (the same Zenoh configuration: a peer listening on TCP
loopback). The payloads are raw-mode ``SolveRequest`` bytes of the 7-DoF sequence of benchmark 1
(one ``client_id``, so the server keeps that session warm, as a control loop would).

Paths, interleaved in rounds (a block of each per round, the order rotating), each request timed
from the call to the decoded reply:

* ``python-client/serve``: ``qpredund.client.Client.solve(problem)``, what a Python user calls
  (request built and serialised, query, reply parsed and its ``seq`` checked);
* ``python-client/serve-model``: the same steps in model mode, as a robot client sends them:
  ``Client.solve(model_request("panda-pose", q, ee_velocity, references, weights, bounds))`` (the
  request built in the call), to a Panda with the sequence's pose task that the server is configured
  with for this run, so the server computes the Jacobians of the same problems;
* ``zenoh-get/serve``: a bare Zenoh querier sending the prebuilt payload to the server;
* ``zenoh-get/serve+publish``: the same to a second server started with ``--publish-state``, with a
  subscriber (a viewer) receiving its ``StepState`` messages: what publishing costs the requests
  (target: p50 <= :data:`PUBLISH_LIMIT` x ``zenoh-get/serve`` p50, same run);
* ``zenoh-get/echo``: the same querier code and payload to the echo: the baseline;
* ``zenoh-get/echo-via-thread``: a diagnostic, the echo replying from a worker thread fed by a
  queue, as the server does (the cost of that hand-over);
* ``rust-client/serve``: the ``qpredund-client`` binary (clients/rust), one run of N requests per
  round (its own seeded random 7-DoF raw requests; it prints p50/p99/max per run, so its p50 and
  p99 here are the medians over the runs and its max the largest). Its ratio is against the echo
  measured from Python (no Rust echo client exists).

* ``zenoh-get/serve-workers``: the same querier to ``qpredund serve --inline-budget-ms 0``, which
  hands every request to the workers' queue (the design before cheap requests were solved on the
  queryable's thread): the baseline of the serving changes, in the same run.

Targets: ``python-client/serve`` p50 <= 1.5x and p99 <= 2x ``zenoh-get/echo`` (p50, p99).

Also timed, in process (:mod:`.handler`): the server's request handler alone and stage by stage,
so that ``serve - echo ~ handler + hand-over`` can be read off; target p50 <= 80 us.

Throughput: 1, 2 and 4 client processes (:mod:`qpredund.bench.load`), each a closed loop with its own
``client_id``, started together, for a fixed time, against the server, the workers-only server
and the echo. Target: the server's 4-client throughput >= 3x the workers-only server's.

The Rust client's model-mode control loop (:func:`control_loop`: ``--robot panda --rate HZ``,
a reply after the period is late) at 100, 500 and 1000 Hz against both servers; alone, with
servers of its own: ``qpredund bench --only control`` (:func:`control_section`). Where the round
trip's time goes, stage by stage: ``--only stages`` (:mod:`.stages`).

Head-of-line (:mod:`.headofline`): a 7-DoF client's round trips alone and beside a slow request
looping on the same key, against both servers.
"""

from __future__ import annotations

import json
import os
import pickle
import re
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import handler, headofline
from .cargo import BINARY, CRATE, DEFAULT_TARGET_DIR, cargo_command, cargo_env, find_cargo
from .common import Progress, Stats, ratio, say, target, time_call
from .procs import child_env, start_echo, start_server
from .sequences import ControlSequence
from .served import CLIENT_ID, CONTROL_ROBOT, MODEL_CONFIG, MODEL_ROBOT

LIMIT = 1.5
P99_LIMIT = 2.0
THROUGHPUT_LIMIT = 3.0
#: Publishing the step states may cost the round trip at most this factor (p50).
PUBLISH_LIMIT = 1.1
_RUST_LINE = re.compile(r"round trip \(us\): p50 ([\d.]+)\s+p99 ([\d.]+)\s+max ([\d.]+)")


def find_rust_client() -> tuple[str | None, str]:
    """The ``qpredund-client`` binary, or ``None`` and why not."""
    explicit = os.environ.get("QPREDUND_CLIENT_BIN")
    if explicit:
        if os.access(explicit, os.X_OK):
            return explicit, ""
        return None, f"QPREDUND_CLIENT_BIN={explicit} is not executable"
    roots = [os.environ.get("CARGO_TARGET_DIR"), str(DEFAULT_TARGET_DIR), str(CRATE / "target")]
    for root in filter(None, roots):
        for profile in ("release", "debug"):
            candidate = Path(root) / profile / BINARY
            if candidate.is_file() and os.access(candidate, os.X_OK):
                return str(candidate), ""
    if find_cargo() is None:
        return None, "cargo not found and no qpredund-client binary built"
    return None, ("no qpredund-client binary built; build it with `make rust` (into CARGO_TARGET_DIR, "
                  "by default ~/.cache/qpredund/cargo-target), or pass --build-rust")


def build_rust_client(timeout: float = 1800.0) -> tuple[str | None, str]:
    """Build the binary with cargo (the project's profile and target folder) and find it."""
    if find_cargo() is None:
        return None, "cargo not found"
    say("round trip: building the Rust client (cargo build --release), minutes on 2 cores")
    try:
        done = subprocess.run(cargo_command("build", "--bin", BINARY), cwd=CRATE,
                              env=cargo_env(child_env()), capture_output=True, text=True,
                              timeout=timeout, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"cargo build failed: {exc}"
    if done.returncode != 0:
        return None, f"cargo build failed: {done.stderr[-500:]}"
    return find_rust_client()


def payloads_of(sequence: ControlSequence, count: int) -> tuple[list, list[bytes]]:
    from ..wire import request_from_problem

    problems = list(sequence.problems[:count])
    payloads = [request_from_problem(p, client_id=CLIENT_ID, seq=k + 1).SerializeToString()
                for k, p in enumerate(problems)]
    return problems, payloads


class _Querier:
    """A bare Zenoh querier, the same code against the server and the echo."""

    def __init__(self, endpoint: str, key: str, timeout: float = 5.0) -> None:
        import zenoh

        from ..service.config import zenoh_config

        self.session = zenoh.open(zenoh_config(mode="client", connect=[endpoint], scout=False))
        self.querier = self.session.declare_querier(key, timeout=timeout)

    def __call__(self, payload: bytes) -> bytes:
        for reply in self.querier.get(payload=payload):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
        raise RuntimeError("no reply")

    def close(self) -> None:
        self.querier.undeclare()
        self.session.close()


class _StateCounter:
    """A subscriber to a server's published step states (what a viewer costs the server)."""

    def __init__(self, endpoint: str) -> None:
        import zenoh

        from ..service.config import zenoh_config

        self.count = 0
        self.session = zenoh.open(zenoh_config(mode="client", connect=[endpoint], scout=False))
        self.subscriber = self.session.declare_subscriber("qpredund/state/**", self._on_sample)

    def _on_sample(self, _sample) -> None:
        self.count += 1

    def close(self) -> int:
        self.subscriber.undeclare()
        self.session.close()
        return self.count


def _rust_batch(binary: str, endpoint: str, requests: int, seed: int) -> dict[str, Any]:
    done = subprocess.run([binary, "--connect", endpoint, "--requests", str(requests),
                           "--warmup", "20", "--seed", str(seed)], capture_output=True, text=True,
                          timeout=300, check=False, env=child_env())
    match = _RUST_LINE.search(done.stdout)
    if done.returncode != 0 or match is None:
        return {"error": f"exit {done.returncode}: {(done.stdout + done.stderr)[-400:]}"}
    return {"p50_us": float(match.group(1)), "p99_us": float(match.group(2)),
            "max_us": float(match.group(3))}


_LATE_LINE = re.compile(r"(\d+) steps: (\d+) ok \((\d+) scaled\), (\d+) late")
#: Rates of the Rust model-mode control loop against the bundled Panda, Hz, and its steps.
CONTROL_RATES = (100.0, 500.0, 1000.0)
CONTROL_STEPS = 2000


def control_loop(binary: str, endpoint: str, rate: float, steps: int = CONTROL_STEPS
                 ) -> dict[str, Any]:
    """The Rust client's model-mode control loop (``--robot panda --rate HZ``): late steps."""
    done = subprocess.run([binary, "--connect", endpoint, "--robot", CONTROL_ROBOT, "--rate", f"{rate:g}",
                           "--requests", str(steps)], capture_output=True, text=True,
                          timeout=steps / rate + 120, check=False, env=child_env())
    late, rtt = _LATE_LINE.search(done.stdout), _RUST_LINE.search(done.stdout)
    if late is None:
        return {"rate_hz": rate, "error": f"exit {done.returncode}: "
                                          f"{(done.stdout + done.stderr)[-400:]}"}
    record: dict[str, Any] = {"rate_hz": rate, "steps": int(late.group(1)),
                              "ok": int(late.group(2)), "late": int(late.group(4)),
                              "exit_code": done.returncode}
    if rtt is not None:
        record.update(p50_us=float(rtt.group(1)), p99_us=float(rtt.group(2)))
    return record


def control_loops(binary: str, endpoints: dict[str, str], steps: int = CONTROL_STEPS
                  ) -> tuple[dict[str, list[dict[str, Any]]], list[dict[str, Any]]]:
    """The control loop at every rate of :data:`CONTROL_RATES` against each server (name ->
    endpoint; the rates interleaved across servers), and the targets of the first server."""
    loops: dict[str, list[dict[str, Any]]] = {name: [] for name in endpoints}
    for rate in CONTROL_RATES:
        for name, endpoint in endpoints.items():
            loops[name].append(control_loop(binary, endpoint, rate, steps))
    targets = []
    for record in loops[next(iter(endpoints))]:
        if "late" in record and record["rate_hz"] in (500.0, 1000.0):
            allowed = 0 if record["rate_hz"] == 500.0 else 0.01 * record["steps"]
            targets.append({
                "what": f"Rust Panda control loop at {record['rate_hz']:g} Hz: late "
                        f"steps <= {allowed:g} of {record['steps']}",
                "ratio": record["late"] / max(allowed, 1.0), "limit": 1.0,
                "met": bool(record["late"] <= allowed), "late": record["late"]})
    return loops, targets


def control_section(binary: str, steps: int = CONTROL_STEPS) -> dict[str, Any]:
    """``qpredund bench --only control``: the control loops alone, against a server and the
    workers-only server started for it (the round trip's servers: the same config)."""
    config_folder = tempfile.TemporaryDirectory(prefix="qpredund-bench-config-")
    config = Path(config_folder.name) / "serve.toml"
    config.write_text(MODEL_CONFIG)
    server = start_server("--config", str(config))
    workers_only = start_server("--config", str(config), "--inline-budget-ms", "0")
    try:
        loops, targets = control_loops(binary, {"serve": server.endpoint,
                                                "serve-workers": workers_only.endpoint}, steps)
    finally:
        codes = {"serve": server.stop(), "serve-workers": workers_only.stop()}
        config_folder.cleanup()
    return {"binary": binary, "control_loop": loops, "targets": targets, "exit_codes": codes}


def throughput(endpoint: str, key: str, payload_file: str, clients: int, duration: float,
               check: bool) -> dict[str, Any]:
    """``clients`` closed-loop processes started together for ``duration`` s: requests per second."""
    commands = [[sys.executable, "-m", "qpredund.bench.load", "--connect", endpoint, "--key", key,
                 "--payloads", payload_file, "--client-id", f"bench-load-{i}",
                 "--duration", f"{duration:.3f}"] + (["--check"] if check else [])
                for i in range(clients)]
    processes = [subprocess.Popen(c, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, text=True, env=child_env())
                 for c in commands]
    outputs: list[dict[str, Any]] = []
    try:
        for process in processes:  # every client connected and warm ...
            assert process.stdout is not None and process.stderr is not None  # PIPE
            line = process.stdout.readline()
            if line.strip() != "ready":
                raise RuntimeError(f"load client did not start: {line!r} "
                                   f"{process.stderr.read()[-400:] if process.poll() is not None else ''}")
        for process in processes:  # ... then all start together
            assert process.stdin is not None  # PIPE
            process.stdin.write("go\n")
            process.stdin.flush()
        for process in processes:
            stdout, stderr = process.communicate(timeout=duration + 60.0)
            try:
                outputs.append(json.loads(stdout.strip().splitlines()[-1]))
            except (IndexError, json.JSONDecodeError):
                outputs.append({"count": 0, "errors": 1, "elapsed_s": duration,
                                "failure": stderr[-400:]})
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
                process.wait()
    total = sum(o["count"] for o in outputs)
    elapsed = max(o["elapsed_s"] for o in outputs)
    return {"clients": clients, "requests": total, "errors": sum(o["errors"] for o in outputs),
            "elapsed_s": elapsed, "requests_per_s": total / elapsed if elapsed > 0 else 0.0,
            "per_client": outputs}


def run(sequence: ControlSequence, *, rounds: int, per_round: int, warmup: int, rust_runs: bool,
        rust_binary: str | None, rust_reason: str, clients: Sequence[int], duration: float
        ) -> dict[str, Any]:
    """Benchmark 4; returns the JSON section."""
    from .._generated.qpredund.v1 import controller_pb2 as pb
    from ..client import Client, model_request
    from ..service.keys import solve_key

    key = solve_key()
    problems, payloads = payloads_of(sequence, 200)
    say("round trip: starting qpredund serve and the echo")
    config_folder = tempfile.TemporaryDirectory(prefix="qpredund-bench-config-")
    config = Path(config_folder.name) / "serve.toml"
    config.write_text(MODEL_CONFIG)
    server = start_server("--config", str(config))
    workers_only = start_server("--inline-budget-ms", "0")
    publishing = start_server("--publish-state")
    echo = start_echo(key)
    echo_thread = start_echo(key, via_thread=True)
    section: dict[str, Any] = {"payload_bytes": {"min": min(map(len, payloads)),
                                                 "max": max(map(len, payloads))},
                               "server": {"command": " ".join(server.command[1:]),
                                          "endpoint": server.endpoint},
                               "server_workers_only": {
                                   "command": " ".join(workers_only.command[1:]),
                                   "endpoint": workers_only.endpoint},
                               "publishing_server": {"command": " ".join(publishing.command[1:]),
                                                     "endpoint": publishing.endpoint},
                               "echo": {"command": " ".join(echo.command[1:]),
                                        "endpoint": echo.endpoint},
                               "echo_via_thread": {"command": " ".join(echo_thread.command[1:]),
                                                   "endpoint": echo_thread.endpoint}}
    try:
        client = Client(connect=[server.endpoint], client_id=CLIENT_ID + "-client", timeout=5.0)
        to_server = _Querier(server.endpoint, key)
        to_workers = _Querier(workers_only.endpoint, key)
        to_publishing = _Querier(publishing.endpoint, key)
        viewer = _StateCounter(publishing.endpoint)
        to_echo = _Querier(echo.endpoint, key)
        to_echo_thread = _Querier(echo_thread.endpoint, key)
        n = len(problems)
        server_times: list[float] = []

        def python_client(i: int) -> None:
            response = client.solve(problems[i % n])
            if response.status not in (pb.STATUS_OK, pb.STATUS_SCALED):
                raise RuntimeError(f"server answered {pb.Status.Name(response.status)}: "
                                   f"{response.message}")
            server_times.append(response.solve_time_us)

        inputs = sequence.inputs[:n]

        def python_client_model(i: int) -> None:
            q, ee_velocity, references = inputs[i % n]
            request = model_request(MODEL_ROBOT, q, ee_velocity, references, sequence.weights,
                                    qdot_min=-sequence.bound, qdot_max=sequence.bound,
                                    client_id=CLIENT_ID + "-model", seq=i + 1)
            response = client.solve(request)
            if response.status not in (pb.STATUS_OK, pb.STATUS_SCALED):
                raise RuntimeError(f"server answered {pb.Status.Name(response.status)}: "
                                   f"{response.message}")

        paths = {"python-client/serve": python_client,
                 "python-client/serve-model": python_client_model,
                 "zenoh-get/serve": lambda i: to_server(payloads[i % n]),
                 "zenoh-get/serve-workers": lambda i: to_workers(payloads[i % n]),
                 "zenoh-get/serve+publish": lambda i: to_publishing(payloads[i % n]),
                 "zenoh-get/echo": lambda i: to_echo(payloads[i % n]),
                 "zenoh-get/echo-via-thread": lambda i: to_echo_thread(payloads[i % n])}
        for function in paths.values():
            for i in range(warmup):
                function(i)
        server_times.clear()
        samples: dict[str, list[float]] = {name: [] for name in paths}
        rust_batches: list[dict[str, Any]] = []
        use_rust = rust_runs and rust_binary is not None
        names = list(paths) + (["rust-client/serve"] if use_rust else [])
        with Progress(rounds * len(names), "round trip") as bar:
            for r in range(rounds):
                order = names[r % len(names):] + names[:r % len(names)]
                for name in order:
                    if name == "rust-client/serve":
                        assert rust_binary is not None  # use_rust
                        rust_batches.append(_rust_batch(rust_binary, server.endpoint, per_round,
                                                        seed=r + 1))
                    else:
                        function = paths[name]
                        for j in range(per_round):
                            i = r * per_round + j
                            elapsed, _ = time_call(lambda: function(i))  # noqa: B023 - called at once
                            samples[name].append(elapsed)
                    bar.update()
        client.close()
        to_server.close()
        to_workers.close()
        to_publishing.close()
        section["publishing_server"]["states_received"] = viewer.close()
        to_echo.close()
        to_echo_thread.close()
        stats = {name: Stats.of(values).as_dict() for name, values in samples.items()}
        echo_p50 = stats["zenoh-get/echo"]["median_us"]
        echo_p99 = stats["zenoh-get/echo"]["p99_us"]
        ratios = {f"{name} p50 / echo p50": ratio(stats[name]["median_us"], echo_p50)
                  for name in stats if name != "zenoh-get/echo"}
        ratios.update({f"{name} p99 / echo p99": ratio(stats[name]["p99_us"], echo_p99)
                       for name in stats if name != "zenoh-get/echo"})
        rust: dict[str, Any]
        targets_extra: list[dict[str, Any]] = []
        if not use_rust:
            rust = {"skipped": rust_reason or "disabled (--quick or --no-rust)"}
        else:
            good = [b for b in rust_batches if "error" not in b]
            rust = {"binary": rust_binary, "runs": len(rust_batches), "requests_per_run": per_round,
                    "batches": rust_batches}
            if good:
                rust.update({"p50_us": float(np.median([b["p50_us"] for b in good])),
                             "p99_us": float(np.median([b["p99_us"] for b in good])),
                             "max_us": float(max(b["max_us"] for b in good))})
                ratios["rust-client/serve p50 / echo p50"] = ratio(rust["p50_us"], echo_p50)
        ratios["serve+publish p50 / serve p50"] = ratio(
            stats["zenoh-get/serve+publish"]["median_us"], stats["zenoh-get/serve"]["median_us"])
        targets = [target(ratios["python-client/serve p50 / echo p50"], LIMIT,
                          f"python-client/serve p50 <= {LIMIT}x zenoh-get/echo p50"),
                   target(ratios["python-client/serve p99 / echo p99"], P99_LIMIT,
                          f"python-client/serve p99 <= {P99_LIMIT}x zenoh-get/echo p99"),
                   target(ratios["serve+publish p50 / serve p50"], PUBLISH_LIMIT,
                          f"zenoh-get/serve+publish p50 <= {PUBLISH_LIMIT}x zenoh-get/serve p50")]
        if use_rust:
            assert rust_binary is not None  # use_rust
            say("round trip: the Rust model-mode control loop (Panda)")
            loops, loop_targets = control_loops(rust_binary, {
                "serve": server.endpoint, "serve-workers": workers_only.endpoint})
            rust["control_loop"] = loops
            targets_extra += loop_targets
        if "rust-client/serve p50 / echo p50" in ratios:
            targets.append(target(ratios["rust-client/serve p50 / echo p50"], LIMIT,
                                  f"rust-client/serve p50 <= {LIMIT}x zenoh-get/echo p50 "
                                  "(echo timed from Python)"))
        section.update({
            "rounds": rounds, "requests_per_round": per_round, "warmup": warmup,
            "stats": stats, "rust": rust, "ratios": ratios, "targets": targets + targets_extra,
            "server_solve_time_us": Stats.of(server_times).as_dict() if server_times else None,
        })
        say("round trip: the handler in process, stage by stage")
        section["handler_in_process"] = handler.run(sequence, payloads,
                                                    count=max(1000, rounds * per_round),
                                                    warmup=max(100, warmup))
        section["targets"] += section["handler_in_process"]["targets"]
        # Throughput.
        with tempfile.TemporaryDirectory(prefix="qpredund-bench-") as folder:
            payload_file = os.path.join(folder, "payloads.pickle")
            with open(payload_file, "wb") as sink:
                pickle.dump(payloads, sink)
            rows: list[dict[str, Any]] = []
            for count in clients:
                say(f"round trip: throughput with {count} client(s)")
                rows.append({"clients": count,
                             "serve": throughput(server.endpoint, key, payload_file, count,
                                                 duration, check=True),
                             "serve-workers": throughput(workers_only.endpoint, key,
                                                         payload_file, count, duration,
                                                         check=True),
                             "echo": throughput(echo.endpoint, key, payload_file, count, duration,
                                                check=False)})
        section["throughput"] = {"duration_s": duration, "rows": rows,
                                 "server_workers": os.cpu_count()}
        last = rows[-1]
        gain = ratio(last["serve"]["requests_per_s"], last["serve-workers"]["requests_per_s"])
        section["throughput"]["serve / serve-workers"] = gain
        section["targets"].append(
            {"what": f"throughput with {last['clients']} clients >= {THROUGHPUT_LIMIT:g}x the "
                     "workers-only server's", "ratio": gain, "limit": THROUGHPUT_LIMIT,
             "met": bool(gain >= THROUGHPUT_LIMIT), "higher_is_better": True})
        say("round trip: a slow request beside a fast one")
        section["head_of_line"] = {
            name: headofline.run(endpoint, problems, count=max(50, per_round),
                                 duration=max(2.0, duration))
            for name, endpoint in (("serve", server.endpoint),
                                   ("serve-workers", workers_only.endpoint))}
    finally:
        config_folder.cleanup()
        section["server"]["exit_code"] = server.stop()
        section["server_workers_only"]["exit_code"] = workers_only.stop()
        section["publishing_server"]["exit_code"] = publishing.stop()
        section["echo"]["exit_code"] = echo.stop()
        section["echo_via_thread"]["exit_code"] = echo_thread.stop()
    return section
