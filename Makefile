# Two commands matter: `make demo` and `make test`. Both create .venv when it is missing.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
# Rust builds are slow on 2 cores: share one target folder across fresh clones unless told otherwise.
export CARGO_TARGET_DIR ?= $(HOME)/.cache/qpredund/cargo-target

.PHONY: demo test venv proto clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(PY) -m qpredund demo

test: $(STAMP)
	$(PY) -m pytest -q

# Regenerate the Python wire code after editing proto/ (tests/test_proto_fresh.py fails while it is stale).
proto: $(STAMP)
	$(PY) -m grpc_tools.protoc -I proto --python_out=qpredund/_generated proto/qpredund/v1/controller.proto

clean:
	rm -rf $(VENV) build *.egg-info
