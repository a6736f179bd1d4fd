# MRR: the two commands a user needs are `make demo` and `make test`.
# Every target sets up what is missing first (tools/setup_env.py is a no-op when up to date).
SHELL := /bin/bash
PYTHON ?= python3.11
# A DDS domain of this run's own, and localhost-only discovery (no packet leaves the host).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 110 )))

.PHONY: demo test setup build lint pytest clean

# The main job: bring the graph up headless, open the door with `force` then `multimode`,
# record bags and write results/demo/ (summary.json, plots, snapshot). Exits 0 only if the door
# reached the target both times.
demo: setup
	@MRR_SKIP_SETUP=1 ./mrr demo

test: setup lint pytest

setup:
	@$(PYTHON) tools/setup_env.py

build:
	@$(PYTHON) tools/setup_env.py --force

lint: setup
	@tools/lint.sh

pytest: setup
	@MRR_SKIP_SETUP=1 ./mrr exec -- python tools/run_tests.py

clean:
	rm -rf build install log
