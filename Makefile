# The product's front door: `make demo` and `make test` each build .venv from nothing.
# Every pip install goes through constraints.txt (torch pinned to the CPU build).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
FOXGLOVE_STAMP := tools/foxglove_decode/node_modules/.installed-stamp
PIP_FLAGS := --disable-pip-version-check -q -c constraints.txt

.PHONY: demo test lint typecheck unit bench clean foxglove ros1

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install $(PIP_FLAGS) -e '.[dev,ray]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/hil land --scenario linear --seed 1

# The three checks run side by side (mypy's minute overlaps the tests); any failing fails.
test: $(STAMP) $(FOXGLOVE_STAMP)
	$(MAKE) --no-print-directory -j3 lint typecheck unit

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
		npm ci --prefix $(FOXGLOVE_CLIENT) --no-audit --no-fund --loglevel=error \
		|| echo "make: npm ci failed: tests/test_live.py's real Foxglove client test will skip"; \
	else echo "npm not found: tests/test_live.py's real Foxglove client test will skip"; fi

unit: $(STAMP) $(FOXGLOVE_STAMP) $(FOXGLOVE_CLIENT)/node_modules/.package-lock.json ros1
	$(BIN)/pytest

# Issue 35's one table (about 2-3 minutes): every figure against its goal, with the
# reference figures of the same run. The release suite's row reads a results file
# (SUITE_JSON=release.json, from `hil suite ... --json` or tools/bench_landing.py --json).
bench: $(STAMP)
	$(BIN)/python tools/bench_all.py $(if $(SUITE_JSON),--suite-json $(SUITE_JSON))

# Foxglove's own MCAP readers (@mcap/core, @foxglove/rosmsg2-serialization), pinned by
# tools/foxglove_decode/package-lock.json: tests/log/test_foxglove_decode.py runs them.
# `make test` installs them where npm is (about 10 s); without npm, or where the npm
# registry cannot be reached, it says so and that one test file is skipped with a reason.
$(FOXGLOVE_STAMP): tools/foxglove_decode/package-lock.json
	@if ! command -v npm >/dev/null 2>&1; then \
	  echo "make: npm not found: tests/log/test_foxglove_decode.py will be skipped"; \
	elif (cd tools/foxglove_decode && npm ci --no-audit --no-fund --ignore-scripts); then \
	  touch $@; \
	else \
	  echo "make: npm ci failed: tests/log/test_foxglove_decode.py will be skipped"; \
	fi

foxglove: $(FOXGLOVE_STAMP)

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .hypothesis

# Debian's real ROS 1 (ros_comm 1.15.15) for tests/ros1: installed with apt-get where
# `make test` runs as root on Debian (a minute or two, once); elsewhere the tests skip
# and say why, except under HIL_REQUIRE_ROS1=1 (.ci/run), where they fail instead.
ROS1_DEBS := ros-core python3-rosbag python3-rospy python3-roslz4 python3-std-msgs \
	python3-sensor-msgs python3-geometry-msgs python3-nav-msgs python3-genmsg python3-genpy \
	ros-std-msgs ros-geometry-msgs ros-sensor-msgs ros-nav-msgs ros-actionlib-msgs \
	ros-message-generation catkin cmake
ros1:
	@if command -v rosbag >/dev/null 2>&1 && command -v catkin_make >/dev/null 2>&1 && /usr/bin/python3 -c 'import rosbag, rospy, roslz4, genpy' 2>/dev/null && [ -f /usr/share/actionlib_msgs/msg/GoalID.msg ]; then \
	  :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "make: installing Debian's ROS 1 for tests/ros1 (apt-get)"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	    $(ROS1_DEBS) >/dev/null \
	  || echo "make: apt-get could not install ROS 1: tests/ros1 will skip (or fail under HIL_REQUIRE_ROS1=1)"; \
	else \
	  echo "make: not root or no apt-get: tests/ros1 (Debian's ROS 1 tools) will skip"; \
	fi
