# make demo: set up .venv if needed, then run the main job with the shipped defaults.
# make test: set up .venv if needed, then run the test suite.
# make check: the fast tier while editing (every test not marked expensive, under 2 minutes).
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
SOURCES := $(shell find ros_ws/src -path '*/build' -prune -o \( -name '*.py' -o -name '*.xml' -o -name '*.cfg' -o -name '*.yaml' \) -print)
# The shipped policies, which quad_policy installs (a policy's name finds them anywhere).
POLICIES := $(wildcard policies/*/model.zip policies/*/*.yaml policies/*/*.pkl policies/*/README.md)

# DDS discovery stays on this machine for everything make starts.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: demo evaluate test check bench lint clean clean-cache

$(VENV)/.deps: requirements.txt
	test -x $(PY) || python3 -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet torch==2.13.0
	$(PIP) install --quiet -r requirements.txt
	touch $@

# A real (non-editable) install: it writes the ament index, package.xml and executables
# under the venv prefix, which `ros2 run` needs and `pip install -e` would not write.
$(VENV)/.installed: $(VENV)/.deps $(SOURCES) $(POLICIES)
	rm -rf ros_ws/src/*/build  # pip would copy a stale build/lib (a removed module) again
	$(PIP) install --quiet --no-deps --no-build-isolation --force-reinstall \
		ros_ws/src/quad_sim ros_ws/src/quad_policy ros_ws/src/quad_train
	touch $@

# The shipped controller (a policy flies the flight config its folder carries).
CONTROLLER ?= default

# The twin in lockstep on the default obstacle scenario, recorded, then its report.
demo: $(VENV)/.installed
	rm -rf runs/demo
	AMENT_PREFIX_PATH=$(abspath $(VENV)) $(VENV)/bin/twin --scenario 3d-obstacles --seed 0 \
		--controller $(CONTROLLER) --record runs/demo/bag
	$(VENV)/bin/report runs/demo/bag --out runs/demo

# The thesis's evaluation table for the shipped controller on every scenario.
evaluate: $(VENV)/.installed
	$(VENV)/bin/quad_train evaluate --controller $(CONTROLLER) --scenario all --episodes 50 \
		--seed 0 --out runs/evaluate

test: $(VENV)/.installed
	$(PY) -m pytest

check: $(VENV)/.installed
	$(PY) -m pytest -m "not expensive"

bench: $(VENV)/.installed
	$(PY) scripts/bench_env.py
	$(PY) scripts/bench_twin.py

lint: $(VENV)/.deps
	$(VENV)/bin/ruff check ros_ws scripts tests

clean:
	rm -rf $(VENV) runs build install log ros_ws/src/*/build ros_ws/src/*/*.egg-info

# Numba's on-disk caches (a cached function is not recompiled when a callee in another file
# changes).
clean-cache:
	find ros_ws/src $(wildcard $(VENV)/lib) -name '*.nbi' -delete -o -name '*.nbc' -delete
