"""The environment every cargo build of the Rust client runs in (tests and benchmarks alike).

The target folder is shared across clones (``~/.cache/qpredund/cargo-target`` unless
``CARGO_TARGET_DIR`` says otherwise) because a cold build takes minutes on 2 cores. cargo keeps one
build-script output for the crate in that folder whichever clone built it, and decides freshness by
modification times, so a clone whose proto differs but is older than the last build would compile
against another clone's generated code. ``QPREDUND_PROTO_SHA256`` (watched by ``clients/rust/build.rs``
with ``rerun-if-env-changed``) re-runs the build script whenever the schema differs from the last run's.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PROTO = ROOT / "proto" / "qpredund" / "v1" / "controller.proto"
DEFAULT_TARGET_DIR = Path.home() / ".cache" / "qpredund" / "cargo-target"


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
    env.setdefault("CARGO_TARGET_DIR", str(DEFAULT_TARGET_DIR))
    cargo = find_cargo()
    if cargo:
        env["PATH"] = f"{Path(cargo).parent}{os.pathsep}{env.get('PATH', '')}"
    env.setdefault("CARGO_TERM_COLOR", "never")
    env["QPREDUND_PROTO_SHA256"] = hashlib.sha256(proto.read_bytes()).hexdigest()
    return env
