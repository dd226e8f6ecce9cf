# One command for the main job, one for the tests.  Both create .venv and install on first use.
#   make demo   -- the main job (see README)
#   make test   -- the test suite
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
# The console script doubles as the install stamp: if it is missing, installing runs again.
STAMP := $(VENV)/bin/dpm-ros
# DDS stays on this machine; each invocation gets its own domain unless one is given.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( ($$$$ % 100) + 100 )))
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export PYTHONUNBUFFERED := 1

.PHONY: install demo lint test test-long bench clean data models

# Editable install (the code runs from this checkout); setup.py's editable_wheel also installs the ROS
# layout into the venv (ament index marker, lib/dpm_ros/<node>, share/dpm_ros/...), so with
# AMENT_PREFIX_PATH=.venv `ros2 run dpm_ros <node>` / `ros2 launch` find the package.  share/ holds
# copies: a change under config/, launch/, msg_docs/ or shims/ installs again.
ROS_LAYOUT_FILES := $(shell find config launch msg_docs shims resource -type f -not -path '*/__pycache__/*' 2>/dev/null)
$(STAMP): setup.py setup.cfg package.xml $(ROS_LAYOUT_FILES)
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade pip "setuptools<80" wheel
	$(VENV)/bin/python -m pip install --quiet torch==2.13.0
	$(VENV)/bin/python -m pip install --quiet -e ".[test]"
	@test -f $(VENV)/share/ament_index/resource_index/packages/dpm_ros -a -x $(VENV)/lib/dpm_ros/smppi_controller \
		-a -f $(VENV)/share/dpm_ros/package.xml || { echo "make install: pip install -e left out the ROS layout" \
		"(ament index marker, lib/dpm_ros, share/dpm_ros) in $(VENV)" >&2; exit 1; }
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/dpm-ros demo

# ruff over the tree (ruff.toml) and mypy over the ROS-free core (mypy.ini); `make test` runs it first.
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

test: $(STAMP) lint
	@rc=0; $(VENV)/bin/python -m pytest -q -m "not long" test || rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests" >&2; exit 1; fi; exit $$rc

# Whole documented workflows and fresh installs (minutes each); CI runs them after `make test`.
test-long: $(STAMP)
	@rc=0; $(VENV)/bin/python -m pytest -q -m long test || rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test-long: pytest collected no tests" >&2; exit 1; fi; exit $$rc

bench: $(STAMP)
	$(VENV)/bin/python -m pip install --quiet -e ".[bench]"
	$(VENV)/bin/dpm-ros bench sim
	$(VENV)/bin/dpm-ros bench controller --json results/bench/controller.json

# The estimation experiment (issue [C]): data, 3 seeds of FF-NN, DPM, the paper-faithful DPM and the DPM
# without the physics guard,
# evaluation into results/estimation/, and the seed-0 models shipped as the package defaults.
RUNS := models/runs
TRAIN := $(VENV)/bin/dpm-ros train --data bags/train --out $(RUNS) --seeds 0,1,2 --threads 1
data: $(STAMP)
	test -f bags/train/campaign.yaml || $(VENV)/bin/dpm-ros collect --out bags/train --minutes 70 --seed 0
	test -f bags/validation/campaign.yaml || $(VENV)/bin/dpm-ros collect --validation --out bags/validation

models: data
	$(TRAIN) --model ffnn
	$(TRAIN) --model dpm
	$(TRAIN) --model dpm --label dpm_paper --steering command --substeps 1 --relaxation off
	$(TRAIN) --model dpm --label dpm_noguard --no-physics-guard
	$(VENV)/bin/dpm-ros evaluate --models $(RUNS)/*.pt --test bags/train --validation bags/validation \
		--out results/estimation --notes results/estimation/NOTES.md
	cp $(RUNS)/ffnn_seed0.pt dpm_ros/models/default/ffnn.pt
	cp $(RUNS)/dpm_seed0.pt dpm_ros/models/default/dpm.pt

clean:
	rm -rf $(VENV) build *.egg-info
