# Everything bootstraps a local .venv from nothing but Python 3.11 and pip.
PYTHON  ?= python3.11
VENV    := .venv
BIN     := $(VENV)/bin
RUNTIME := $(VENV)/.installed-runtime
DEV     := $(VENV)/.installed-dev

.PHONY: demo test lint install clean

$(BIN)/python:
	@command -v $(PYTHON) >/dev/null || { echo "error: $(PYTHON) not found; install Python 3.11 or run 'make PYTHON=/path/to/python3.11 ...'"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

# The package and its runtime dependencies: all that `make demo` needs.
$(RUNTIME): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $@

# The dev extra on top (pytest, ruff, mypy, pre-commit, the tests' GPyTorch, Ray).
$(DEV): pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e '.[dev]'
	touch $(RUNTIME) $@

install: $(DEV)

demo: $(RUNTIME)
	rm -rf runs/demo
	$(BIN)/bps run abs inverted-pendulum --episodes 400 --out runs/demo
	$(BIN)/bps plot runs/demo --out runs/demo/curves.png
	@echo "learning curves written to runs/demo/curves.png"

test: $(DEV)
	$(BIN)/python -m pytest

lint: $(DEV)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/mypy

clean:
	rm -rf $(VENV) runs
