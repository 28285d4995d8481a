"""Helpers of the reliability and security tests (test_reliability.py, test_security.py).

* :func:`qp_violations` / :func:`assert_safe_qp`: the output-safety check every test applies to a
  QP reply: ``qdot`` finite, inside ``[qdot_min, qdot_max]``, ``J_n qd = s Xd_n`` and ``G qd <= h``
  to the controller's own acceptance tolerances (:mod:`qpredund.controller`).
* :class:`LoadClient`: one load-generating client *process* (this file run as a script), driven
  over its stdin/stdout and stopped by its PID.
* :func:`launch_server`: ``qpredund serve`` on any endpoint (``tls/...``), reusing
  :class:`qpredund.service.process.ServerProcess`; :func:`server_zid`, :func:`server_id`,
  :func:`probe_session`, :func:`replies`, :func:`wait_until`.
* :func:`make_certificates`: a test CA, a server certificate for ``localhost`` and client
  certificates of the CA with the common names ``robot``, ``perception`` and ``intruder`` (the
  subjects of configs/zenoh-acl-tls.json5, and one it does not name), made with ``openssl`` (as
  tests/test_rust_client.py does) or, without it, with the ``cryptography`` package; ``None`` when
  neither is there. Keys live in the test's tmp dir only.
* :func:`config_from_example`: a real Zenoh file from one of ``configs/zenoh-*.json5``, with its
  placeholder paths and passwords replaced, so that the committed examples are what is tested.

Run as a script (``python reliability_helpers.py load-client ENDPOINT INDEX``) it is the load
client: it prints ``ready``, then for each line ``N`` on stdin sends N requests and prints one JSON
line of results; it exits when stdin closes.
"""

from __future__ import annotations

import json
import math
import os
import select
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np

from qpredund import Controller
from qpredund._generated.qpredund.v1 import controller_pb2 as pb
from qpredund.controller import INEQUALITY_TOLERANCE, TASK_TOLERANCE
from qpredund.formulation import demanding_rows, formulate
from qpredund.problem import Problem

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"
#: Statuses whose reply carries a qdot.
WITH_QDOT = (pb.STATUS_OK, pb.STATUS_SCALED)
#: Longest wait for one load-client phase, s: a hang guard, not a performance bound.
PHASE_TIMEOUT_S = 300.0


# -- output safety ---------------------------------------------------------------------------------

def qp_violations(problem: Problem, response: pb.SolveResponse) -> list[str]:
    """What is wrong with ``response`` as the QP's answer to ``problem`` (empty: safe).

    A reply without ``qdot`` (infeasible, singular, solver_failed, an error) is safe by definition;
    one with a ``qdot`` must be finite, inside the bounds (the controller clips solver noise onto
    them, so no tolerance beyond 1e-12), meet ``J_n qd = s Xd_n`` to TASK_TOLERANCE relative and
    every finite row of ``G qd <= h`` to INEQUALITY_TOLERANCE relative.
    """
    qdot = np.asarray(response.qdot, dtype=np.float64)
    if qdot.size == 0:
        if response.status in WITH_QDOT:
            return [f"status {pb.Status.Name(response.status)} without a qdot"]
        return []
    problems: list[str] = []
    if response.status not in WITH_QDOT:
        problems.append(f"a qdot with status {pb.Status.Name(response.status)}")
    qp = formulate(problem)
    if qdot.shape != (qp.n,):
        return problems + [f"qdot has {qdot.size} values, expected {qp.n}"]
    if not np.isfinite(qdot).all():
        return problems + [f"non-finite qdot {qdot.tolist()}"]
    slack = 1e-12 * (1.0 + np.abs(qdot))
    below = np.flatnonzero(qdot < qp.lb - slack)
    above = np.flatnonzero(qdot > qp.ub + slack)
    if below.size or above.size:
        problems.append(f"qdot outside its bounds at joints {sorted({*below, *above})}: "
                        f"{qdot.tolist()} not in [{qp.lb.tolist()}, {qp.ub.tolist()}]")
    scale = response.task_scale
    if not (math.isfinite(scale) and 0.0 <= scale <= 1.0):
        problems.append(f"task_scale {scale!r} not in [0, 1]")
    with np.errstate(over="ignore", invalid="ignore"):
        residual = qp.A @ qdot - scale * qp.b
    allowed = TASK_TOLERANCE * max(1.0, _norm(qp.b))
    if not _norm(residual) <= allowed * (1.0 + 1e-9):
        problems.append(f"|J_n qd - s Xd_n| = {_norm(residual):.3g} > {allowed:.3g}")
    if qp.n_in:
        # The rows as the controller poses them: a row that rest violates (h < 0, not relaxable)
        # reads G qd <= s h, acceleration rows widen by sigma r (formulation module docstring).
        bound = np.where(demanding_rows(qp), scale * qp.h, qp.h)
        if qp.relaxation is not None:
            bound = bound + response.acceleration_relaxation * qp.relaxation
        finite = np.isfinite(bound)
        excess = qp.G[finite] @ qdot - bound[finite]
        limit = INEQUALITY_TOLERANCE * np.maximum(1.0, np.abs(bound[finite])) * (1.0 + 1e-9)
        if (excess > limit).any():
            problems.append(f"inequality rows violated by up to {float(excess.max()):.3g}")
    return problems


def _norm(vector: np.ndarray) -> float:
    """The 2-norm without overflow for finite entries (``|(1e200, 0)|`` is 1e200, not inf)."""
    vector = np.asarray(vector, dtype=np.float64)
    if vector.size == 0:
        return 0.0
    largest = float(np.max(np.abs(vector)))
    if largest == 0.0 or not math.isfinite(largest):
        return largest
    return largest * float(np.linalg.norm(vector / largest))


def assert_safe_qp(problem: Problem, response: pb.SolveResponse) -> None:
    found = qp_violations(problem, response)
    assert not found, f"unsafe QP output (seq {response.seq}): {'; '.join(found)}"


# -- the load client -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Variant:
    """One request kind of the load test: where it goes, what it asks, what must come back."""

    key: str
    request: pb.SolveRequest
    problem: Problem
    status: int
    qdot: np.ndarray


def load_variants() -> list[Variant]:
    """The request kinds of the load test, each with its local Controller solve.

    Raw mode (the paper's arm with bounds from loose to binding, so some answers are ``scaled``)
    and model mode (``planar3`` and ``panda`` as served by default).
    """
    from qpredund.client import model_request
    from qpredund.examples import PAPER_THETA0, paper_example
    from qpredund.robots import load_robot
    from qpredund.step import build_problem
    from qpredund.wire import STATUS_TO_PROTO, request_from_problem

    variants: list[Variant] = []

    def add(key: str, request: pb.SolveRequest, problem: Problem) -> None:
        result = Controller().solve(problem)
        qdot = np.asarray(result.qdot if result.qdot is not None else [], dtype=np.float64)
        variants.append(Variant(key, request, problem, STATUS_TO_PROTO[result.status], qdot))

    for limit in (0.05, 0.12, 0.5):
        for velocity in ((0.1, 0.0), (0.0, 0.08), (-0.05, 0.05)):  # (0, 0.08) at 0.05 is scaled
            problem = paper_example(ee_velocity=velocity, qdot_limit=limit)
            add("qpredund/solve", request_from_problem(problem), problem)
    planar = load_robot({"kind": "planar", "link_lengths": [1.0, 1.0, 1.0]})
    for shift in (0.0, 0.3, -0.4):
        q = [PAPER_THETA0[0] + shift, PAPER_THETA0[1] - shift, 0.2 * shift]
        refs = {"link1": [-0.02, 0.01], "link2": [0.0, -0.03]}
        problem = build_problem(planar, q, refs, {}, [0.1, -0.05])
        add("qpredund/robots/planar3/solve", model_request("planar3", q, [0.1, -0.05], refs),
            problem)
    panda = load_robot({"kind": "panda"})
    for q in ([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8], [0.4, -0.2, 0.3, -1.7, -0.2, 1.9, 0.1]):
        refs = {"panda_link4": [0.05, 0.0, 0.0]}
        for velocity in ([0.1, 0.0, 0.05], [3.0, 0.0, 0.0]):  # the second is scaled
            problem = build_problem(panda, q, refs, {}, velocity)
            add("qpredund/robots/panda/solve", model_request("panda", q, velocity, refs), problem)
    return variants


def load_schedule(variants: Sequence[Variant]) -> list[int]:
    """Indices into ``variants``, each ``ok`` one four times and each ``scaled`` one once: a
    scaled answer (an LP and a second QP) costs 20-100 times an ``ok`` one on the server."""
    return [k for k, v in enumerate(variants) for _ in range(4 if v.status == pb.STATUS_OK else 1)]


def _check_reply(replies: list, seq: int, status: int, expected: np.ndarray, problem: Problem,
                 report: dict) -> str | None:
    """None when ``replies`` is exactly one normal reply with ``seq``, ``status`` and ``expected``
    (to 1e-7) that is a safe QP output; else what is wrong. Updates ``report``'s tallies."""
    oks = [reply.ok for reply in replies if reply.ok is not None]
    errs = [reply.err for reply in replies if reply.err is not None]
    if len(oks) != 1 or errs:
        return (f"seq {seq}: {len(oks)} normal and {len(errs)} error replies "
                f"{[e.payload.to_bytes()[:80] for e in errs]}")
    response = pb.SolveResponse.FromString(oks[0].payload.to_bytes())
    name = pb.Status.Name(response.status)
    report["by_status"][name] = report["by_status"].get(name, 0) + 1
    violations = qp_violations(problem, response)
    if violations:
        report["unsafe"] += 1
        return f"seq {seq}: unsafe output: {'; '.join(violations)}"
    if response.seq != seq:
        return f"seq {seq}: the reply carries seq {response.seq}"
    qdot = np.asarray(response.qdot)
    if response.status != status or qdot.shape != expected.shape:
        return f"seq {seq}: status {name}, expected {pb.Status.Name(status)}"
    diff = float(np.max(np.abs(qdot - expected))) if qdot.size else 0.0
    report["max_diff"] = max(report["max_diff"], diff)
    if not diff <= 1e-7:
        return f"seq {seq}: qdot differs from the local solve by {diff:.3g}"
    return None


def _load_client_main(endpoint: str, index: int) -> int:
    """The load client process: see the module docstring."""
    import zenoh

    from qpredund.service.config import zenoh_config
    from qpredund.wire import STATUS_TO_PROTO

    variants = load_variants()
    schedule = load_schedule(variants)
    client_id = f"load-{index}" if index % 2 else ""  # odd clients use warm-started sessions
    # A session's answers depend on its own history (the warm start): they are checked against a
    # local Controller per session that sees the same requests in the same order.
    replicas: dict[str, Controller] = {}
    config = zenoh_config(mode="client", connect=[endpoint])
    session = zenoh.open(config)
    queriers = {key: session.declare_querier(key, consolidation=zenoh.ConsolidationMode.NONE,
                                             timeout=60.0)
                for key in {variant.key for variant in variants}}
    print("ready", flush=True)
    sent = 0
    for line in sys.stdin:
        count = int(line)
        report = {"requests": 0, "matched": 0, "replies": 0, "failures": [], "unsafe": 0,
                  "max_diff": 0.0, "by_status": {}}
        for _ in range(count):
            variant = variants[schedule[(sent + 11 * index) % len(schedule)]]
            seq = index * 10**8 + sent + 1
            sent += 1
            request = pb.SolveRequest()
            request.CopyFrom(variant.request)
            request.seq, request.client_id = seq, client_id
            report["requests"] += 1
            replies = list(queriers[variant.key].get(payload=request.SerializeToString()))
            report["replies"] += len(replies)
            if client_id:  # the session's replica sees every request, answered or not
                result = replicas.setdefault(variant.request.robot, Controller()).solve(
                    variant.problem)
                status = STATUS_TO_PROTO[result.status]
                expected = np.asarray([] if result.qdot is None else result.qdot)
            else:
                status, expected = variant.status, variant.qdot
            failure = _check_reply(replies, seq, status, expected, variant.problem, report)
            if failure is None:
                report["matched"] += 1
            elif len(report["failures"]) < 5:
                report["failures"].append(failure)
        print(json.dumps(report), flush=True)
    for querier in queriers.values():
        querier.undeclare()
    session.close()
    return 0


class LoadClient:
    """A load client process (this file as a script); every wait is bounded; stopped by PID."""

    def __init__(self, endpoint: str, index: int) -> None:
        self.index = index
        self.process = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), "load-client", endpoint, str(index)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
            bufsize=1)

    def _line(self, timeout: float) -> str:
        ready, _, _ = select.select([self.process.stdout], [], [], timeout)
        if not ready:
            raise AssertionError(f"load client {self.index} silent for {timeout:.0f} s")
        line = self.process.stdout.readline()
        if not line:
            raise AssertionError(f"load client {self.index} exited ({self.process.poll()}): "
                                 f"{self.process.stderr.read()[-3000:]}")
        return line.strip()

    def wait_ready(self, timeout: float = 120.0) -> None:
        line = self._line(timeout)
        assert line == "ready", line

    def start_phase(self, count: int) -> None:
        self.process.stdin.write(f"{count}\n")
        self.process.stdin.flush()

    def phase_report(self, timeout: float = PHASE_TIMEOUT_S) -> dict:
        return json.loads(self._line(timeout))

    def stop(self) -> int:
        """Close stdin (the client exits by itself); SIGKILL its PID if it does not."""
        if self.process.poll() is None:
            try:
                self.process.stdin.close()
            except OSError:
                pass
            try:
                return self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.kill(self.process.pid, signal.SIGKILL)
        return self.process.wait(timeout=20)


# -- servers, sessions, waiting ------------------------------------------------------------------

def launch_server(listen: str, *args: str, ready_timeout: float = 60.0):
    """``qpredund serve --listen LISTEN ARGS...`` (any scheme, e.g. ``tls/localhost:PORT``).

    The same :class:`~qpredund.service.process.ServerProcess` as ``start_server`` returns (ready
    line awaited, stopped by its PID); ``start_server`` itself always listens on ``tcp/``.
    """
    from qpredund.service.process import READY_MARK, ServerProcess, ServerStartError, _pump

    command = [sys.executable, "-m", "qpredund", "serve", "--listen", listen, *args]
    process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
    port = int(listen.rsplit(":", 1)[1])
    server = ServerProcess(process, listen, port, tuple(command))
    threading.Thread(target=_pump, args=(process.stderr, server._queue), daemon=True).start()
    if not server.wait_for_line(READY_MARK, ready_timeout):
        if process.poll() is None:
            server.stop(signal.SIGKILL)
        raise ServerStartError(f"not ready: {' '.join(command)}\n{server.log}")
    return server


def _started_field(server, name: str) -> str:
    for line in server.log.splitlines():
        if " started id=" in line:
            for word in line.split(" started ", 1)[1].split():
                if word.startswith(f"{name}="):
                    return word[len(name) + 1:]
    raise AssertionError(f"no '{name}=' in a 'started' line of the log:\n{server.log}")


def server_zid(server) -> str:
    """The Zenoh id a server logged at start (its replies' ``replier_id.zid``)."""
    return _started_field(server, "zid")


def server_id(server) -> str:
    """The server id a server logged at start (``SolveResponse.server_id``, its token's name)."""
    return _started_field(server, "id")


def stopped_counts(server) -> dict[str, int]:
    """The counters of a stopped server's last log line ("N solved, N invalid, ...")."""
    import re

    match = re.search(r"stopped \([^)]*\): (\d+) solved, (\d+) invalid, (\d+) refused, "
                      r"(\d+) internal errors", server.log)
    assert match, server.log[-2000:]
    return dict(zip(("solved", "invalid", "refused", "internal_errors"), map(int, match.groups())))


def probe_session(endpoints: Sequence[str], mode: str = "peer", config_file: str | None = None):
    """A raw Zenoh session (scouting off, no listening port) to count replies with."""
    import zenoh

    from qpredund.service.config import zenoh_config

    config = zenoh_config(mode=mode, connect=list(endpoints), config_file=config_file)
    config.insert_json5("listen/endpoints", "[]")
    return zenoh.open(config)


def replies(session, key: str, payload: bytes, timeout: float = 10.0, target=None) -> list:
    """Every reply to one query, consolidation off (so duplicates would show); ``target`` a
    ``zenoh.QueryTarget`` (default: Zenoh's, BEST_MATCHING)."""
    import zenoh

    return list(session.get(key, payload=payload, timeout=timeout, target=target,
                            consolidation=zenoh.ConsolidationMode.NONE))


def wait_until(condition: Callable[[], bool], timeout: float, step: float = 0.05) -> bool:
    """Poll ``condition`` until it holds or ``timeout`` s passed (a bounded loop)."""
    deadline = time.monotonic() + timeout
    while True:
        if condition():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(step)


def bounded_call(function: Callable[[], object], limit: float) -> tuple[str, object, float]:
    """Run ``function`` in a thread; ``(outcome, value, seconds)`` where outcome is ``"ok"``,
    the exception's class name, or ``"hang"`` when it did not return within ``limit`` s."""
    box: dict[str, object] = {}

    def run() -> None:
        try:
            box["value"] = function()
            box["outcome"] = "ok"
        except BaseException as exc:  # noqa: BLE001 - reported to the caller
            box["value"] = exc
            box["outcome"] = type(exc).__name__

    started = time.monotonic()
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(limit)
    elapsed = time.monotonic() - started
    if thread.is_alive():
        return "hang", None, elapsed
    return str(box["outcome"]), box.get("value"), elapsed


# -- certificates and configs ----------------------------------------------------------------------

#: Common names of the CA's client certificates (``robot`` is ``Certificates.client_cert``).
CLIENT_NAMES = ("robot", "perception", "intruder")


@dataclass(frozen=True)
class Certificates:
    ca: Path
    server_cert: Path
    server_key: Path
    client_cert: Path
    client_key: Path
    stranger_cert: Path      # self-signed, same CN as the client: not from the CA
    stranger_key: Path
    tool: str

    def client(self, common_name: str) -> tuple[Path, Path]:
        """``(certificate, key)`` of the CA's client certificate with ``common_name`` (one of
        ``CLIENT_NAMES``)."""
        if common_name not in CLIENT_NAMES:
            raise KeyError(f"no test certificate for the common name {common_name!r}")
        if common_name == "robot":
            return self.client_cert, self.client_key
        return self.ca.parent / f"{common_name}.pem", self.ca.parent / f"{common_name}.key"


def _openssl(directory: Path, *args: str) -> None:
    subprocess.run(["openssl", *args], cwd=directory, check=True, capture_output=True, timeout=60)


def _with_openssl(d: Path) -> Certificates:
    _openssl(d, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out",
             "ca.pem", "-days", "2", "-subj", "/CN=qpredund-test-ca")
    clients = [("client" if cn == "robot" else cn, cn,
                f"subjectAltName=DNS:{cn}\nextendedKeyUsage=clientAuth\n") for cn in CLIENT_NAMES]
    for name, cn, ext in [("server", "localhost", "subjectAltName=DNS:localhost\n"), *clients]:
        _openssl(d, "req", "-newkey", "rsa:2048", "-nodes", "-keyout", f"{name}.key", "-out",
                 f"{name}.csr", "-subj", f"/CN={cn}")
        (d / f"{name}.ext").write_text(ext)
        _openssl(d, "x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
                 "-CAcreateserial", "-out", f"{name}.pem", "-days", "2", "-extfile", f"{name}.ext")
    _openssl(d, "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "stranger.key",
             "-out", "stranger.pem", "-days", "2", "-subj", "/CN=robot")
    return _certificates(d, "openssl")


def _with_cryptography(d: Path) -> Certificates:
    import datetime

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import rsa
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.timezone.utc)

    def key_pair(name: str):
        key = rsa.generate_private_key(public_exponent=65537, key_size=2048)
        (d / f"{name}.key").write_bytes(key.private_bytes(
            serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption()))
        return key

    def certificate(name: str, cn: str, key, issuer_key, issuer_name, ca: bool,
                    san: str | None = None, client: bool = False):
        subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])
        builder = (x509.CertificateBuilder().subject_name(subject)
                   .issuer_name(issuer_name or subject).public_key(key.public_key())
                   .serial_number(x509.random_serial_number())
                   .not_valid_before(now - datetime.timedelta(minutes=5))
                   .not_valid_after(now + datetime.timedelta(days=2))
                   .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True))
        if san:
            builder = builder.add_extension(x509.SubjectAlternativeName([x509.DNSName(san)]),
                                            critical=False)
        if client:
            builder = builder.add_extension(
                x509.ExtendedKeyUsage([ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
        cert = builder.sign(issuer_key, hashes.SHA256())
        (d / f"{name}.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        return cert

    ca_key = key_pair("ca")
    ca = certificate("ca", "qpredund-test-ca", ca_key, ca_key, None, True)
    certificate("server", "localhost", key_pair("server"), ca_key, ca.subject, False,
                san="localhost")
    for cn in CLIENT_NAMES:
        name = "client" if cn == "robot" else cn
        certificate(name, cn, key_pair(name), ca_key, ca.subject, False, san=cn, client=True)
    stranger_key = key_pair("stranger")
    certificate("stranger", "robot", stranger_key, stranger_key, None, False, san="robot",
                client=True)
    return _certificates(d, "cryptography")


def _certificates(d: Path, tool: str) -> Certificates:
    return Certificates(d / "ca.pem", d / "server.pem", d / "server.key", d / "client.pem",
                        d / "client.key", d / "stranger.pem", d / "stranger.key", tool)


def certificate_tool() -> str | None:
    """``"openssl"``, ``"cryptography"`` or None: what :func:`make_certificates` would use."""
    if shutil.which("openssl"):
        return "openssl"
    import importlib.util

    return "cryptography" if importlib.util.find_spec("cryptography") else None


def make_certificates(directory: Path, tool: str | None = None) -> Certificates:
    """Test certificates in ``directory`` (see the module docstring); never committed."""
    tool = tool or certificate_tool()
    directory.mkdir(parents=True, exist_ok=True)
    if tool == "openssl":
        return _with_openssl(directory)
    if tool == "cryptography":
        return _with_cryptography(directory)
    raise RuntimeError("neither openssl nor the cryptography package is available")


def config_from_example(name: str, replacements: Mapping[str, str], out: Path) -> Path:
    """``configs/<name>`` with each placeholder replaced (each must occur), written to ``out``."""
    text = (CONFIGS / name).read_text(encoding="utf-8")
    for placeholder, value in replacements.items():
        assert placeholder in text, f"{name} lost its placeholder {placeholder!r}"
        text = text.replace(placeholder, value)
    out.write_text(text, encoding="utf-8")
    return out


def json_config(path: Path, data: Mapping) -> Path:
    """Write a Zenoh config (JSON is JSON5) and return its path."""
    path.write_text(json.dumps(data, indent=1), encoding="utf-8")
    return path


def rss_mib(pid: int) -> float:
    import psutil

    return psutil.Process(pid).memory_info().rss / 2**20


def describe(values: Iterable[float]) -> str:
    values = list(values)
    return ", ".join(f"{v:.1f}" for v in values)


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "load-client":
        sys.exit(_load_client_main(sys.argv[2], int(sys.argv[3])))
    print(f"usage: {sys.argv[0]} load-client ENDPOINT INDEX", file=sys.stderr)
    sys.exit(2)
