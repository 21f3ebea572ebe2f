# The product's front door: `make demo` and `make test` each build .venv from nothing.
# Every pip install goes through constraints.txt (torch pinned to the CPU build).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
PIP_FLAGS := --disable-pip-version-check -q -c constraints.txt

.PHONY: demo test lint typecheck unit bench clean foxglove

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install $(PIP_FLAGS) -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/hil land --scenario linear --seed 1

test: lint typecheck unit

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

typecheck: $(STAMP)
	$(BIN)/mypy

unit: $(STAMP)
	$(BIN)/pytest

bench: $(STAMP)
	$(BIN)/python tools/bench_pipeline.py
	$(BIN)/python tools/bench_landing.py
	$(BIN)/python tools/bench_replay.py

# Foxglove's own MCAP readers (@mcap/core, @foxglove/rosmsg2-serialization), pinned by
# tools/foxglove_decode/package-lock.json: tests/log/test_foxglove_decode.py runs them
# when installed (it is skipped without node or without them).
foxglove:
	cd tools/foxglove_decode && npm ci --no-audit --no-fund --ignore-scripts

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .hypothesis
