# Everything bootstraps a local .venv from nothing but Python 3.11 and pip.
PYTHON  ?= python3.11
VENV    := .venv
BIN     := $(VENV)/bin
RUNTIME := $(VENV)/.installed-runtime
DEV     := $(VENV)/.installed-dev

.PHONY: demo test test-all lint install lock clean

$(BIN)/python:
	@command -v $(PYTHON) >/dev/null || { echo "error: $(PYTHON) not found; install Python 3.11 or run 'make PYTHON=/path/to/python3.11 ...'"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# The package and its runtime dependencies, at the versions of the lock file: all that
# `make demo` needs.
$(RUNTIME): pyproject.toml requirements/runtime.lock | $(BIN)/python
	$(BIN)/pip install --quiet -r requirements/runtime.lock
	$(BIN)/pip install --quiet --no-deps -e .
	touch $@

# The dev extra on top (pytest, ruff, mypy, pre-commit, the tests' GPyTorch, Ray, ONNX).
$(DEV): pyproject.toml requirements/dev.lock | $(BIN)/python
	$(BIN)/pip install --quiet -r requirements/dev.lock
	$(BIN)/pip install --quiet --no-deps -e '.[dev]'
	touch $(RUNTIME) $@

install: $(DEV)

demo: $(RUNTIME)
	rm -rf runs/demo
	$(BIN)/bps run abs inverted-pendulum --target-return 950 --out runs/demo
	$(BIN)/bps plot runs/demo --out runs/demo/curves.png
	@echo "learning curves written to runs/demo/curves.png"

test: $(DEV)
	$(BIN)/python -m pytest

# Every test, the slow ones too, and the deep-RL references (their extra is installed first).
test-all: $(DEV)
	$(BIN)/pip install --quiet -e '.[deeprl]'
	$(BIN)/python -m pytest -m ""

lint: $(DEV)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy

# Resolve pyproject.toml's ranges again in fresh environments and pin the outcome.
lock:
	rm -rf .lock-venv && $(PYTHON) -m venv .lock-venv && .lock-venv/bin/pip install --quiet -e .
	.lock-venv/bin/pip freeze --exclude-editable | grep -v '^bps' > requirements/runtime.lock
	.lock-venv/bin/pip install --quiet -e '.[dev]'
	.lock-venv/bin/pip freeze --exclude-editable | grep -v '^bps' > requirements/dev.lock
	rm -rf .lock-venv

clean:
	rm -rf $(VENV) runs
