"""The Rust client (clients/rust): `cargo test`, and its binary against a live server.

Needs cargo; without it every test here is skipped, saying so. Nothing here builds: the build step
of ``make test`` (``make rust``, :mod:`qpredund.bench.cargo`) builds the binary, the example and the
test executables before pytest, because a cold build takes longer than a test's timeout (minutes on
2 cores). A test whose binary is missing, or was built from other sources than this clone's, fails
saying to run that step. The build goes to ``$CARGO_TARGET_DIR`` when set, else
``~/.cache/qpredund/cargo-target`` (outside the clone, so that fresh clones reuse it).

The live server is ``python -m qpredund serve --listen tcp/127.0.0.1:<free port>`` (multicast
scouting is off by default), started as a subprocess and stopped by its PID.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from qpredund.bench.cargo import (
    CRATE,
    cargo_command,
    cargo_env,
    client_binary,
    example_binary,
    find_cargo,
    prebuilt_problem,
)

ROOT = Path(__file__).resolve().parent.parent
#: `cargo test` only runs here (the build step compiled it); the bound is the test's timeout's.
CARGO_TEST_TIMEOUT_S = 240
SERVER_READY_TIMEOUT_S = 60.0
ROBOT = "planar3"  # served by default (qpredund/service/config.py)


CARGO = find_cargo()

pytestmark = [
    pytest.mark.rust,
    pytest.mark.skipif(CARGO is None, reason="cargo not found (PATH, ~/.cargo/bin): the Rust "
                       "client tests need a Rust toolchain; install it with rustup to run them"),
]


def run_cargo(*args: str) -> subprocess.CompletedProcess[str]:
    started = time.monotonic()
    done = subprocess.run(cargo_command(*args), cwd=CRATE, env=cargo_env(), capture_output=True,
                          text=True, timeout=CARGO_TEST_TIMEOUT_S)
    print(f"cargo {' '.join(args)}: {time.monotonic() - started:.1f} s")
    assert done.returncode == 0, (f"cargo {' '.join(args)} failed ({done.returncode}):\n"
                                  f"{done.stdout[-4000:]}\n{done.stderr[-8000:]}")
    return done


def prebuilt(path: Path) -> Path:
    """``path``, made by the build step from this clone's sources; else the test fails saying so."""
    problem = prebuilt_problem(path)
    if problem:
        pytest.fail(problem, pytrace=False)
    return path


@pytest.fixture(scope="module")
def binary() -> Path:
    return prebuilt(client_binary())


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def run_client(binary: Path, *args: str, timeout: float = 300.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(binary), *args], capture_output=True, text=True, timeout=timeout)


def server_command(endpoint: str) -> list[str]:
    return [sys.executable, "-m", "qpredund", "serve", "--listen", endpoint]


@functools.cache
def _serve_exists() -> bool:
    done = subprocess.run([sys.executable, "-m", "qpredund", "serve", "--help"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    return done.returncode == 0


def _wait_ready(proc: subprocess.Popen, endpoint: str, log: Path,
                zenoh_config: Path | None = None) -> None:
    """Bounded: until the server's liveliness token `qpredund/servers/*` answers."""
    import zenoh

    config = zenoh.Config.from_file(str(zenoh_config)) if zenoh_config else zenoh.Config()
    config.insert_json5("mode", '"client"')
    config.insert_json5("connect/endpoints", f'["{endpoint}"]')
    config.insert_json5("scouting/multicast/enabled", "false")
    deadline = time.monotonic() + SERVER_READY_TIMEOUT_S
    last: object = None
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"the server exited ({proc.returncode}) before it was ready:\n"
                        f"{log.read_text(errors='replace')[-4000:]}")
        try:
            session = zenoh.open(config)
        except Exception as exc:  # not listening yet
            last = exc
            time.sleep(0.2)
            continue
        try:
            while time.monotonic() < deadline and proc.poll() is None:
                replies = list(session.liveliness().get("qpredund/servers/*", timeout=1.0))
                if any(reply.ok is not None for reply in replies):
                    return
                time.sleep(0.1)
        finally:
            session.close()
    pytest.fail(f"the server on {endpoint} was not ready within {SERVER_READY_TIMEOUT_S} s "
                f"({last!r}):\n{log.read_text(errors='replace')[-4000:]}")


@contextlib.contextmanager
def running_server(endpoint: str, log: Path, *, zenoh_config: Path | None = None,
                   ready_config: Path | None = None):
    """`qpredund serve --listen endpoint` in a subprocess, stopped by its PID.

    ``zenoh_config`` is the server's Zenoh file; ``ready_config`` the one the readiness probe
    connects with (a client's, for a secured server)."""
    if not _serve_exists():
        pytest.skip("`python -m qpredund serve` is not there (the service, issue 4)")
    command = server_command(endpoint)
    if zenoh_config is not None:
        command += ["--zenoh-config", str(zenoh_config)]
    with log.open("wb") as out:
        proc = subprocess.Popen(command, cwd=ROOT, stdin=subprocess.DEVNULL, stdout=out,
                                stderr=subprocess.STDOUT)
    try:
        _wait_ready(proc, endpoint, log, ready_config)
        yield proc
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGTERM)
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait(timeout=15)


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    log = tmp_path_factory.mktemp("rust-server") / "server.log"
    with running_server(endpoint, log):
        yield endpoint


RTT = re.compile(r"^round trip \(us\): p50 ([\d.]+)\s+p99 ([\d.]+)\s+max ([\d.]+)", re.M)


def test_cargo_test_passes(binary: Path) -> None:
    """The test executables were compiled by the build step with the binary (its check stands for
    theirs: same sources), so this only runs them."""
    done = run_cargo("test")
    results = re.findall(r"^test result: (\w+)\. (\d+) passed; (\d+) failed", done.stdout, re.M)
    assert results and all(r[0] == "ok" and r[2] == "0" for r in results), done.stdout[-4000:]
    assert sum(int(r[1]) for r in results) >= 20, results
    print(done.stdout[-2000:])


def test_binary_validates_its_arguments(binary: Path) -> None:
    assert run_client(binary, "--help").returncode == 0
    for args, words in [
        ((), "--connect"),
        (("--connect", "tcp/127.0.0.1:7447"), "--requests"),
        (("--connect", "tcp/127.0.0.1:7447", "--requests", "0"), "--requests"),
        (("--connect", "tcp/127.0.0.1:7447", "--requests", "5", "--rate", "100"), "--robot"),
        (("--connect", "tcp/127.0.0.1:7447", "--requests", "5", "--robot", "a/b", "--rate", "9"),
         "--robot"),
        (("--connect", "tcp/127.0.0.1:7447", "--requests", "5", "--frobnicate", "1"), "unknown"),
    ]:
        done = run_client(binary, *args, timeout=30)
        assert done.returncode == 2, (args, done.stdout, done.stderr)
        assert words in done.stderr, (args, done.stderr)


def test_unreachable_server_fails(binary: Path) -> None:
    done = run_client(binary, "--connect", f"tcp/127.0.0.1:{free_port()}", "--requests", "3",
                      timeout=60)
    assert done.returncode == 1, (done.stdout, done.stderr)
    assert "cannot open the Zenoh session" in done.stderr


def test_raw_mode_against_live_server(binary: Path, server: str) -> None:
    done = run_client(binary, "--connect", server, "--requests", "300", "--seed", "7",
                      "--timeout-ms", "2000")
    assert done.returncode == 0, (done.stdout, done.stderr)
    assert "300 requests" in done.stdout and ", 0 failed" in done.stdout, done.stdout
    match = RTT.search(done.stdout)
    assert match, done.stdout
    p50, p99, worst = map(float, match.groups())
    assert 0 < p50 <= p99 <= worst
    print(done.stdout)


def test_control_loop_against_live_server(binary: Path, server: str) -> None:
    done = run_client(binary, "--connect", server, "--robot", ROBOT, "--rate", "100",
                      "--requests", "200")
    assert done.returncode == 0, (done.stdout, done.stderr)
    steps = re.search(r"200 steps: (\d+) ok .*?, (\d+) late .*?, (\d+) failed", done.stdout)
    assert steps, done.stdout
    ok, late, failed = map(int, steps.groups())
    assert failed == 0 and ok + late == 200 and ok > 0, done.stdout
    print(done.stdout)


def test_unknown_robot_fails_cleanly(binary: Path, server: str) -> None:
    done = run_client(binary, "--connect", server, "--robot", "no_such_robot", "--rate", "50",
                      "--requests", "3", "--timeout-ms", "500", timeout=60)
    assert done.returncode == 1, (done.stdout, done.stderr)
    assert "no_such_robot" in done.stderr


def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=60)


@pytest.mark.skipif(shutil.which("openssl") is None, reason="openssl not found: it makes the "
                    "test certificates of the TLS test")
def test_tls_and_password_against_live_server(binary: Path, tmp_path: Path) -> None:
    """The client reaches a server that wants TLS and a user/password; a wrong password fails."""
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem",
             "-days", "2", "-subj", "/CN=qpredund-test-ca", cwd=tmp_path)
    _openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "server.key", "-out", "server.csr",
             "-subj", "/CN=localhost", cwd=tmp_path)
    (tmp_path / "ext.cnf").write_text("subjectAltName=DNS:localhost\n")
    _openssl("x509", "-req", "-in", "server.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
             "-CAcreateserial", "-out", "server.pem", "-days", "2", "-extfile", "ext.cnf",
             cwd=tmp_path)
    (tmp_path / "users.txt").write_text("robot:s3cret\n")
    server_config = tmp_path / "server.json5"
    server_config.write_text(json.dumps({"transport": {
        "auth": {"usrpwd": {"user": "server", "password": "unused",
                            "dictionary_file": str(tmp_path / "users.txt")}},
        "link": {"tls": {"listen_private_key": str(tmp_path / "server.key"),
                         "listen_certificate": str(tmp_path / "server.pem")}}}}))

    def client_config(password: str) -> Path:
        path = tmp_path / f"client-{password}.json5"
        path.write_text(json.dumps({"mode": "client", "transport": {
            "auth": {"usrpwd": {"user": "robot", "password": password}},
            "link": {"tls": {"root_ca_certificate": str(tmp_path / "ca.pem")}}}}))
        return path

    endpoint = f"tls/localhost:{free_port()}"
    good = client_config("s3cret")
    with running_server(endpoint, tmp_path / "server.log", zenoh_config=server_config,
                        ready_config=good):
        done = run_client(binary, "--zenoh-config", str(good), "--connect", endpoint,
                          "--requests", "50")
        assert done.returncode == 0, (done.stdout, done.stderr)
        assert ", 0 failed" in done.stdout, done.stdout
        for bad in (client_config("wrong"), None):
            args = ["--zenoh-config", str(bad)] if bad else []
            done = run_client(binary, *args, "--connect", endpoint, "--requests", "3", timeout=60)
            assert done.returncode == 1, (bad, done.stdout, done.stderr)
            assert "cannot open the Zenoh session" in done.stderr
        plain = run_client(binary, "--connect", endpoint.replace("tls/", "tcp/"),
                           "--requests", "3", timeout=60)
        assert plain.returncode == 1, (plain.stdout, plain.stderr)


def test_example_avoids_a_branch_with_the_collision_rows():
    """clients/rust/examples/avoid_branch.rs against a server of configs/serve_ur5.toml (issue 17)."""
    from qpredund.service.process import start_server

    example = prebuilt(example_binary("avoid_branch"))
    server = start_server(config=ROOT / "configs" / "serve_ur5.toml")
    try:
        done = subprocess.run([str(example), "--connect", server.endpoint], capture_output=True,
                              text=True, timeout=300)
    finally:
        assert server.stop() == 0
    assert done.returncode == 0, done.stdout + done.stderr
    free, constrained = done.stdout.splitlines()[:2]
    assert "TOUCHES the branch" in free and "0 without a command" in free
    assert "clear of the branch" in constrained and "0 without a command" in constrained
