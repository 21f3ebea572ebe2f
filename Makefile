# The product's front door: `make demo` and `make test` each build .venv from nothing.
# Every pip install goes through constraints.txt (torch pinned to the CPU build).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
PIP_FLAGS := --disable-pip-version-check -q -c constraints.txt

.PHONY: demo test lint typecheck unit bench clean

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

# The Foxglove WebSocket client of tests/test_live.py (npm packages, pinned by the lock).
FOXGLOVE_CLIENT := tests/foxglove_client
# Without npm the test skips (and says why) rather than failing the whole run.
$(FOXGLOVE_CLIENT)/node_modules/.package-lock.json: $(FOXGLOVE_CLIENT)/package-lock.json
	@if command -v npm >/dev/null; then \
		npm ci --prefix $(FOXGLOVE_CLIENT) --no-audit --no-fund --loglevel=error; \
	else echo "npm not found: tests/test_live.py's real Foxglove client test will skip"; fi

unit: $(STAMP) $(FOXGLOVE_CLIENT)/node_modules/.package-lock.json
	$(BIN)/pytest

bench: $(STAMP)
	$(BIN)/python tools/bench_pipeline.py
	$(BIN)/python tools/bench_landing.py
	$(BIN)/python tools/bench_replay.py

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .hypothesis
