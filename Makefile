# tps_lab: `make demo`, `make test`, `make bench` on a fresh machine with python3 (+ venv) and make.
VENV ?= .venv
PY = $(VENV)/bin/python
STAMP = $(VENV)/.tps_lab-installed
ROS_HOME_DIR = $(CURDIR)/.ros_home

# Every process that uses ROS: discovery on this machine only, and a DDS domain of its
# own for this run (shell PID mod 200 + 1, in 1..200 <= 232) so that concurrent runs
# (a developer's and CI's) do not hear each other. HOME/ROS_HOME: rclpy's log dir.
ROS_ENV = ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
	ROS_DOMAIN_ID=$$(( $$$$ % 200 + 1 )) \
	HOME=$(ROS_HOME_DIR) ROS_HOME=$(ROS_HOME_DIR)

.PHONY: venv test test-fast demo demo-inprocess bench docs clean distclean

venv: $(STAMP)

# Re-runs only when one of these files changed. pip is upgraded first: the legacy
# `setup.py develop` path of old pips would honour setup.cfg [develop] script_dir and
# hide the console scripts in $(VENV)/lib/tps_lab instead of $(VENV)/bin.
$(STAMP): requirements.txt setup.py setup.cfg package.xml
	$(PY) -m pip --version >/dev/null 2>&1 || python3 -m venv --clear $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check --upgrade pip
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install --quiet --disable-pip-version-check -e .
	touch $@

# the whole suite, every tier (CI runs this)
test: venv
	mkdir -p $(ROS_HOME_DIR)
	$(ROS_ENV) $(PY) -m pytest -q test

# everything but the flights against the SIL plant: unit, in-process simulation, nodes over DDS
test-fast: venv
	mkdir -p $(ROS_HOME_DIR)
	$(ROS_ENV) $(PY) -m pytest -q test/unit test/sim test/node

# regenerate docs/nodes/*.md from the parameter tables (a test fails when they differ)
docs: venv
	$(PY) -m tps_shell.catalog --write

# the Fig 2.10 slung-load flight through every node (tps_sitl picks its own free domain id)
demo: venv
	mkdir -p $(ROS_HOME_DIR)
	rm -rf out/demo
	$(ROS_ENV) $(PY) -m tps_sim_bridge.sitl.runner run config/scenarios/slung_load_circle.yaml --out out/demo

# the quadrotor circle with controller and plant in one process (no ROS)
demo-inprocess: venv
	mkdir -p $(ROS_HOME_DIR)
	$(ROS_ENV) $(PY) -m tps_sim_bridge.figures.demo --out out/demo_inprocess

bench: venv
	mkdir -p $(ROS_HOME_DIR)
	@set -e; found=0; for f in bench/bench_*.py; do \
	  [ -f "$$f" ] || continue; found=1; echo "== $$f"; \
	  $(ROS_ENV) $(PY) "$$f"; \
	done; [ $$found = 1 ] || { echo "no bench/bench_*.py found" >&2; exit 1; }

clean:
	rm -rf build install log out $(ROS_HOME_DIR) .pytest_cache .hypothesis *.egg-info

distclean: clean
	rm -rf $(VENV)
