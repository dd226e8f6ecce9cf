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

.PHONY: install demo test bench clean

$(STAMP): setup.py setup.cfg package.xml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade pip "setuptools<80" wheel
	$(VENV)/bin/python -m pip install --quiet torch==2.13.0
	$(VENV)/bin/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/dpm-ros demo

test: $(STAMP)
	@rc=0; $(VENV)/bin/python -m pytest -q test || rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests" >&2; exit 1; fi; exit $$rc

bench: $(STAMP)
	$(VENV)/bin/dpm-ros bench sim

clean:
	rm -rf $(VENV) build *.egg-info
