"""Two clones in turn, one shared cargo target folder: the second must build and pass (issue 19).

The Makefile shares ``$CARGO_TARGET_DIR`` (default ``~/.cache/qpredund/cargo-target``) across clones
because a cold build of the Rust client takes minutes on 2 cores. cargo fingerprints a path package
relative to its root and keeps one build-script output for it, whichever clone built it:

- a build script compiled in clone A is reused in clone B, so anything it baked in at compile time
  (``env!("CARGO_MANIFEST_DIR")``) still points at A. With the ``env!`` build script of before the fix,
  B failed with "protoc failed: Could not make proto path relative: .../clone-a/...";
- freshness is by modification time, so a B whose proto differs from A's but is older than A's build
  would compile against A's generated code (``QPREDUND_PROTO_SHA256`` re-runs the script).

Both clones are made before A is built, as when two clones exist side by side: B's files are then older
than A's build (made after it, B's newer files would force a recompile and hide the bugs). B's proto
carries one more message, which B's generated code must have.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import pytest

from qpredund.bench.cargo import cargo_command, cargo_env
from test_rust_client import CARGO, ROOT

#: Each clone compiles the crate itself (its build script's run, the library, the binary, the vector
#: test), never the dependencies: the build step of ``make test`` compiled them into the shared
#: folder. Both clones took 79 s at a load average of 5-6 on 2 cores; the bound is for the crate
#: alone (a cold build of the dependencies took 13-20 minutes).
CLONE_TIMEOUT_S = 900

pytestmark = [
    pytest.mark.rust,
    pytest.mark.skipif(CARGO is None, reason="cargo not found (PATH, ~/.cargo/bin): the Rust "
                       "client tests need a Rust toolchain; install it with rustup to run them"),
    pytest.mark.timeout(2 * CLONE_TIMEOUT_S + 60),
]

#: What the crate reads from the clone: itself, the wire schema (build.rs) and the vectors (tests).
CLONE_PARTS = ("clients/rust", "proto", "tests/vectors")
PROTO = Path("proto/qpredund/v1/controller.proto")
MARKER = "TwoClonesMarker"


def make_clone(destination: Path) -> Path:
    """A copy of the parts of the repository the crate reads, laid out as in the repository, with
    fresh modification times like ``git clone`` (``shutil.copy``, not ``copy2``)."""
    for part in CLONE_PARTS:
        shutil.copytree(ROOT / part, destination / part, copy_function=shutil.copy,
                        ignore=shutil.ignore_patterns("target", "*.pyc"))
    return destination / "clients" / "rust"


def build_and_test(clone: Path) -> subprocess.CompletedProcess[str]:
    """The vector tests (they need the build script's generated code and the vectors on disk)."""
    crate = clone / "clients" / "rust"
    started = time.monotonic()
    done = subprocess.run(cargo_command("test", "--test", "vectors"), cwd=crate,
                          env=cargo_env(proto=clone / PROTO), capture_output=True, text=True,
                          timeout=CLONE_TIMEOUT_S)
    print(f"cargo test --test vectors in {crate}: {time.monotonic() - started:.1f} s")
    return done


def generated_code(env: dict[str, str]) -> list[str]:
    """Every prost output of the crate in the shared target folder."""
    build = Path(env["CARGO_TARGET_DIR"]) / "release" / "build"
    return [path.read_text() for path in build.glob("qpredund-client-*/out/qpredund.v1.rs")]


def test_second_clone_builds_after_the_first_is_deleted(tmp_path: Path) -> None:
    first, second = tmp_path / "clone-a", tmp_path / "clone-b"
    make_clone(first)
    make_clone(second)
    with (second / PROTO).open("a") as proto:
        proto.write(f"\n// Only in clone B (tests/test_rust_two_clones.py).\n"
                    f"message {MARKER} {{\n  uint32 value = 1;\n}}\n")
    done = build_and_test(first)
    assert done.returncode == 0, f"clone A failed:\n{done.stdout[-3000:]}\n{done.stderr[-6000:]}"
    assert not any(MARKER in code for code in generated_code(cargo_env())), "A saw B's proto"
    shutil.rmtree(first)

    done = build_and_test(second)
    assert done.returncode == 0, f"clone B failed:\n{done.stdout[-3000:]}\n{done.stderr[-6000:]}"
    assert "clone-a" not in done.stderr, done.stderr[-6000:]
    assert "test result: ok" in done.stdout, done.stdout[-3000:]
    assert any(MARKER in code for code in generated_code(cargo_env())), (
        "clone B compiled against another clone's generated code")
