"""Two clones in turn, one shared cargo target folder: the second must build and pass (issue 19).

The Makefile shares ``$CARGO_TARGET_DIR`` (default ``~/.cache/qpredund/cargo-target``) across clones
because a cold build of the Rust client takes minutes on 2 cores. cargo fingerprints a path package
relative to its root, so a build script compiled in clone A is reused in clone B; anything it baked in
at compile time (``env!("CARGO_MANIFEST_DIR")``) still points at A. This test copies the crate, the
proto and the test vectors into clones A and B, builds and runs the vector tests in A, deletes A, and
does the same in B into the same target folder. B is made before A is built, as when two clones exist
side by side: its files are then older than A's build, so cargo reuses what A compiled (it does not
track ``CARGO_MANIFEST_DIR`` in its fingerprints; made after A's build, B's newer files would hide the
bug by forcing a recompile). With the ``env!`` build script of before this fix, B failed with
"protoc failed: Could not make proto path relative: .../clone-a/...".
"""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

import pytest

from test_rust_client import BUILD_TIMEOUT_S, CARGO, ROOT, cargo_env

pytestmark = [
    pytest.mark.rust,
    pytest.mark.skipif(CARGO is None, reason="cargo not found (PATH, ~/.cargo/bin): the Rust "
                       "client tests need a Rust toolchain; install it with rustup to run them"),
    pytest.mark.timeout(2 * BUILD_TIMEOUT_S + 600),
]

#: What the crate reads from the clone: itself, the wire schema (build.rs) and the vectors (tests).
CLONE_PARTS = ("clients/rust", "proto", "tests/vectors")


def make_clone(destination: Path) -> Path:
    """A copy of the parts of the repository the crate reads, laid out as in the repository, with
    fresh modification times like ``git clone`` (``shutil.copy``, not ``copy2``)."""
    for part in CLONE_PARTS:
        shutil.copytree(ROOT / part, destination / part, copy_function=shutil.copy,
                        ignore=shutil.ignore_patterns("target", "*.pyc"))
    return destination / "clients" / "rust"


def build_and_test(crate: Path) -> subprocess.CompletedProcess[str]:
    """The vector tests (they need the build script's generated code and the vectors on disk)."""
    assert CARGO is not None
    started = time.monotonic()
    done = subprocess.run([CARGO, "test", "--release", "--locked", "-j", "2", "--test", "vectors"],
                          cwd=crate, env=cargo_env(), capture_output=True, text=True,
                          timeout=BUILD_TIMEOUT_S)
    print(f"cargo test --test vectors in {crate}: {time.monotonic() - started:.1f} s")
    return done


def test_second_clone_builds_after_the_first_is_deleted(tmp_path: Path) -> None:
    first = make_clone(tmp_path / "clone-a")
    second = make_clone(tmp_path / "clone-b")
    done = build_and_test(first)
    assert done.returncode == 0, f"clone A failed:\n{done.stdout[-3000:]}\n{done.stderr[-6000:]}"
    shutil.rmtree(tmp_path / "clone-a")

    done = build_and_test(second)
    assert done.returncode == 0, f"clone B failed:\n{done.stdout[-3000:]}\n{done.stderr[-6000:]}"
    assert "clone-a" not in done.stderr, done.stderr[-6000:]
    assert "test result: ok" in done.stdout, done.stdout[-3000:]
