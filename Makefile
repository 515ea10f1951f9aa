# touchsdf-ros: the two commands users need are `make demo` and `make test`; both set up what is
# missing first (venv, pinned pip packages, CMake path fix, colcon build), idempotently.
SHELL := /bin/bash
.DEFAULT_GOAL := help
RUN := source env.sh &&
# the 25 slowest tests are listed at the end of a run: where CI's time goes
PYTEST_ARGS ?= --durations=25
OUT ?= out
DEMO_ARGS ?=

.PHONY: help setup build test test-fast lint demo bench clean distclean

help:  ## list the targets
	@grep -E '^[a-z-]+:.*##' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  make %-10s %s\n", $$1, $$2}'

setup:  ## create .venv, install requirements.txt, fix the wheels' CMake paths, colcon build (idempotent)
	@bash tools/setup.sh

build: setup  ## alias of setup (colcon build is part of it)

test: setup  ## run the whole test suite (unit + integration over DDS); 23-80 minutes on 2 cores (README)
	@$(RUN) python -m pytest $(PYTEST_ARGS)

test-fast: setup  ## unit tests only (no node processes)
	@$(RUN) python -m pytest -m "not integration" $(PYTEST_ARGS)

lint: setup  ## ruff over the whole tree
	@$(RUN) ruff check src tests benchmarks tools

demo: setup  ## the main job: the graph over DDS on an unseen object, 20 touches, results in $(OUT)/
	@$(RUN) install/touchsdf_bringup/lib/touchsdf_bringup/bringup --output $(OUT) $(DEMO_ARGS)

bench: setup  ## run every benchmark and write docs/benchmarks.md
	@$(RUN) benchmarks/run_all

clean:  ## remove colcon build products (keeps .venv)
	rm -rf build install log

distclean: clean  ## also remove .venv and generated data
	rm -rf .venv out data runs
