# MRR: the two commands a user needs are `make test` and (later) `make demo`.
# Every target sets up what is missing first (tools/setup_env.py is a no-op when up to date).
SHELL := /bin/bash
PYTHON ?= python3.11
# A DDS domain of this run's own, and localhost-only discovery (no packet leaves the host).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 110 )))

.PHONY: test setup build lint pytest clean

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
