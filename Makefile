# redundant_pkm: every target sets up what it needs from nothing (scripts/setup_venv.sh).
#   make test    set up .venv (ROS 2 wheels, pkm_msgs, this package) and run the whole test suite
#   make demo    set up, then run the project's main job (see README)
#   make bench   set up (plus benchmark-only packages), then print the speed tables
#   make colcon  build both packages as a normal ROS 2 workspace would (into .build/colcon)
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
PYTEST_ARGS ?=

.PHONY: all venv msgs test demo bench colcon clean distclean

all: test

venv:
	@scripts/setup_venv.sh all

msgs:
	@scripts/setup_venv.sh msgs

test: venv
	$(PY) -m pytest $(PYTEST_ARGS)

demo: venv
	$(PY) -m pkm_tools.experiment --out results

bench: venv
	@scripts/setup_venv.sh bench
	$(PY) bench/run_all.py --readme README.md

colcon: venv
	@scripts/colcon_build.sh .build/colcon

clean:
	rm -rf .build build install log .pytest_cache

distclean: clean
	rm -rf $(VENV) .venv.lock
