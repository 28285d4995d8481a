# Two commands matter: `make demo` and `make test`. Both create .venv when it is missing.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
# Rust builds are slow on 2 cores: share one target folder across fresh clones unless told otherwise.
export CARGO_TARGET_DIR ?= $(HOME)/.cache/qpredund/cargo-target

.PHONY: demo test lint rust venv proto clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev,viewer,robots,mujoco]'
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m qpredund demo

# The viewer's screenshot tests drive Debian's headless Chromium (installed once, when missing).
CHROMIUM := /usr/bin/chromium

# ruff and mypy on the package (config in pyproject.toml); `make test` runs them first and stops on a finding.
lint: $(STAMP)
	$(VENV)/bin/ruff check qpredund
	$(VENV)/bin/mypy

# The Rust client, its example and the test executables of `cargo test`, built before pytest (the
# tests only run them): a cold build takes 4-26 minutes on 2 cores, more than a test's timeout.
# Prints its time; without cargo it says so and the Rust tests are skipped.
rust: $(STAMP)
	$(PY) -m qpredund.bench.cargo

test: lint rust
	@test -x $(CHROMIUM) || { apt-get update -qq && apt-get install -y -qq chromium >/dev/null; } || \
		echo "make test: could not install chromium; the viewer's browser tests will be skipped"
	QPREDUND_REQUIRE_MUJOCO=1 $(PY) -m pytest -q

# Regenerate the Python wire code after editing proto/ (tests/test_proto_fresh.py fails while it is stale).
proto: $(STAMP)
	$(PY) -m grpc_tools.protoc -I proto --python_out=qpredund/_generated --pyi_out=qpredund/_generated \
		proto/qpredund/v1/controller.proto

clean:
	rm -rf $(VENV) build *.egg-info

# Benchmarks (not part of `make test`): `make bench` or `make bench BENCH_ARGS=--quick`. Results go
# to build/bench (JSON, plots, profiles of missed targets). OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE (set
# on some processors for old OpenBLAS builds) slow a current numpy down: unset for this command only.
.PHONY: bench
BENCH_ARGS ?=
bench: $(STAMP)
	$(PY) -c "import pink, pyinstrument, threadpoolctl, psutil" 2>/dev/null || \
		$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev,robots,bench]'
	env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE $(PY) -m qpredund bench --profile \
		--json build/bench/results.json --out build/bench $(BENCH_ARGS)
