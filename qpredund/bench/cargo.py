"""Every cargo run of the Rust client (the build step of ``make test``, the tests, the benchmarks).

The target folder is shared across clones (``~/.cache/qpredund/cargo-target`` unless
``CARGO_TARGET_DIR`` says otherwise) because a cold build takes minutes on 2 cores. cargo keeps one
build-script output for the crate in that folder whichever clone built it, and decides freshness by
modification times, so a clone whose proto differs but is older than the last build would compile
against another clone's generated code. ``QPREDUND_PROTO_SHA256`` (watched by ``clients/rust/build.rs``
with ``rerun-if-env-changed``) re-runs the build script whenever the schema differs from the last run's.

``python -m qpredund.bench.cargo`` (``make rust``, the step of ``make test`` before pytest) builds
what the tests run: the binary, the examples and every test executable. A cold build is longer than
any test's timeout, so no test builds: they check with :func:`prebuilt_problem` that the step's
outputs are there and were built from this clone's sources, and fail saying to run the step.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CRATE = ROOT / "clients" / "rust"
PROTO = ROOT / "proto" / "qpredund" / "v1" / "controller.proto"
DEFAULT_TARGET_DIR = Path.home() / ".cache" / "qpredund" / "cargo-target"
#: One profile for the build and ``cargo test``, so that the dependencies compile once; no ``-j``:
#: cargo's default is the number of cores this process may use.
PROFILE = ("--release", "--locked")
#: The build step: what the tests run (the binary, the examples), then the test executables of
#: ``cargo test`` (unit, wire vectors, loopback), so that the tests' own cargo runs only run them.
STEPS = (("build", "--bins", "--examples"), ("test", "--no-run"))
BINARY = "qpredund-client"
#: Written by the build step next to its outputs: which sources they were built from.
STAMP = "qpredund-prebuilt.json"
RUN_THE_STEP = "run the build step `make rust` (`make test` runs it first; `python -m qpredund.bench.cargo`)"


def find_cargo() -> str | None:
    """cargo on PATH, else rustup's ``~/.cargo/bin/cargo``, else ``None``."""
    found = shutil.which("cargo")
    if found:
        return found
    home = Path.home() / ".cargo" / "bin" / "cargo"
    return str(home) if home.is_file() and os.access(home, os.X_OK) else None


def cargo_env(base: dict[str, str] | None = None, proto: Path = PROTO) -> dict[str, str]:
    """``base`` (default: this process's environment) with the shared target folder, cargo's folder
    on PATH (cargo calls rustc from there when PATH lacks it) and the digest of ``proto``."""
    env = dict(os.environ if base is None else base)
    # cargo reads a relative folder from its working directory (the crate's), the tests from theirs.
    env["CARGO_TARGET_DIR"] = os.path.abspath(env.get("CARGO_TARGET_DIR") or DEFAULT_TARGET_DIR)
    cargo = find_cargo()
    if cargo:
        env["PATH"] = f"{Path(cargo).parent}{os.pathsep}{env.get('PATH', '')}"
    env.setdefault("CARGO_TERM_COLOR", "never")
    env["QPREDUND_PROTO_SHA256"] = hashlib.sha256(proto.read_bytes()).hexdigest()
    return env


def cargo_command(*args: str) -> list[str]:
    """``cargo ARGS`` in the project's one profile (cargo must exist: see :func:`find_cargo`)."""
    cargo = find_cargo()
    if cargo is None:
        raise FileNotFoundError("cargo not found (PATH, ~/.cargo/bin)")
    return [cargo, *args, *PROFILE]


def release_dir(env: dict[str, str] | None = None) -> Path:
    return Path((env or cargo_env())["CARGO_TARGET_DIR"]) / "release"


def client_binary(env: dict[str, str] | None = None) -> Path:
    return release_dir(env) / BINARY


def example_binary(name: str, env: dict[str, str] | None = None) -> Path:
    return release_dir(env) / "examples" / name


def _outputs(env: dict[str, str]) -> list[Path]:
    examples = sorted(path.stem for path in (CRATE / "examples").glob("*.rs"))
    return [client_binary(env), *(example_binary(name, env) for name in examples)]


def sources_digest(crate: Path = CRATE, proto_dir: Path = ROOT / "proto") -> str:
    """Of every file cargo reads to build the crate: the crate's own (not its ``target``) and the
    schema. By content: modification times differ between clones of the same commit."""
    digest = hashlib.sha256()
    for top in (crate, proto_dir):
        files = []
        for folder, subfolders, names in os.walk(top):
            if Path(folder) == crate:
                subfolders[:] = [name for name in subfolders if name != "target"]
            files += [Path(folder) / name for name in names]
        for path in sorted(files):
            digest.update(f"{top.name}/{path.relative_to(top).as_posix()}\0".encode())
            digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_stamp(env: dict[str, str]) -> Path:
    stamp = release_dir(env) / STAMP
    outputs = {str(path): _file_digest(path) for path in _outputs(env)}
    stamp.write_text(json.dumps({"sources": sources_digest(), "outputs": outputs}, indent=1))
    return stamp


def prebuilt_problem(path: Path, env: dict[str, str] | None = None) -> str | None:
    """Why ``path`` is not the build step's output for this clone's sources, or ``None``.

    The target folder is shared: another clone's build step, a ``cargo build`` by hand or
    tests/test_rust_two_clones.py may have replaced the file since, so its content is checked."""
    env = env or cargo_env()
    stamp = release_dir(env) / STAMP
    if not path.is_file():
        return f"{path} is missing: {RUN_THE_STEP}"
    if not stamp.is_file():
        return f"{path} was not made by the build step (no {stamp}): {RUN_THE_STEP}"
    recorded = json.loads(stamp.read_text())
    if recorded.get("sources") != sources_digest():
        return (f"{path} was built from other sources than this clone's clients/rust and proto "
                f"(an edit since, or another clone's build): {RUN_THE_STEP}")
    if recorded.get("outputs", {}).get(str(path)) != _file_digest(path):
        return f"{path} changed after the build step (another cargo run): {RUN_THE_STEP}"
    return None


def build() -> int:
    """The build step; its exit code. Without cargo it says so and succeeds: the tests that need
    the Rust client are then skipped, with that reason."""
    if find_cargo() is None:
        print("make rust: cargo not found (PATH, ~/.cargo/bin): the Rust client is not built and its "
              "tests will be skipped; install Rust with rustup to run them")
        return 0
    env = cargo_env()
    started = time.monotonic()
    for step in STEPS:
        begun = time.monotonic()
        done = subprocess.run(cargo_command(*step), cwd=CRATE, env=env, check=False)
        print(f"make rust: cargo {' '.join(step)} {' '.join(PROFILE)}: {time.monotonic() - begun:.1f} s",
              flush=True)
        if done.returncode != 0:
            return done.returncode
    write_stamp(env)
    print(f"make rust: the Rust client built in {time.monotonic() - started:.1f} s "
          f"({env['CARGO_TARGET_DIR']}, {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    sys.exit(build())
