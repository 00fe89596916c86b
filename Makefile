# The two commands of the README: `make demo` and `make test`. Each sets up .venv when it is
# missing or older than the pinned requirements or a package's setup files.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PKGS := src/sphere_common src/sphere_control src/sphere_sim src/sphere_log src/sphere_harness \
	src/sphere_viz src/sphere_sweep
SETUP_FILES := requirements.txt $(foreach p,$(PKGS),$(p)/setup.py $(p)/setup.cfg $(p)/package.xml) \
	$(wildcard src/*/*/*.c) $(wildcard src/sphere_interfaces/*.* src/sphere_interfaces/*/*.*) \
	$(wildcard vendor/*/*.* vendor/*/*/*.*) scripts/build_interfaces.py
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: venv demo test lint test-pure test-ros bench clean

venv: $(STAMP)

$(STAMP): $(SETUP_FILES)
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	@# the URDF parser of the tests, without the mesh stack its trimesh[easy] extra would pull
	@# in (25 packages; the robot model has primitives only): its own needs are pinned above
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps yourdfpy==0.0.60
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation $(foreach p,$(PKGS),-e $(p))
	@# the message and action packages (CMake + rosidl generators from the pinned wheels)
	$(BIN)/python scripts/build_interfaces.py
	@# setup.cfg puts the executables in lib/<pkg>/ (the ament layout that `ros2 run` uses);
	@# link them into bin/ as well so they are ordinary console scripts of the venv.
	@for exe in $(VENV)/lib/sphere_*/sphere_*; do ln -sf "$$(realpath $$exe)" $(BIN)/; done
	@touch $@

lint: $(STAMP)
	$(BIN)/flake8 src tests bench scripts

test-pure: $(STAMP)
	$(BIN)/python -m pytest -p no:cacheprovider tests/pure

test-ros: $(STAMP)
	$(BIN)/python -m pytest -p no:cacheprovider tests/ros

test: lint $(STAMP)
	$(BIN)/python -m pytest -p no:cacheprovider tests

demo: $(STAMP)
	$(BIN)/python scripts/demo.py $(DEMO_ARGS)

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) build install log .pytest_cache
