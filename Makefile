# vcable_ros: `make run` and `make test` are the two set-up commands (README).
# Every target that starts DDS keeps it on loopback.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PYTHONDONTWRITEBYTECODE := 1

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv run test test-busy test-avx2 lint bench bags plot clean help

# The AVX2 code paths of an x86-64 without AVX-512 (e.g. an AMD EPYC), forced on any:
# OpenBLAS's Haswell kernels, numpy without its AVX-512 dispatch targets (numpy 2.4's names).
AVX2 := OPENBLAS_CORETYPE=Haswell NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR"
# The suite, as every test target runs it.
PYTEST := $(BIN)/python -m pytest test

help:  ## list targets
	@grep -E '^[a-z0-9-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/:.*## /\t/'

$(STAMP): requirements.lock setup.py setup.cfg package.xml
	@echo "[make] creating $(VENV) from requirements.lock"
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet -r requirements.lock
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	@# setup.cfg puts console scripts in lib/vcable_ros, where `ros2 run` looks;
	@# link them into bin so the plain names work in the venv too.
	@for exe in $(VENV)/lib/vcable_ros/*; do ln -sf ../lib/vcable_ros/$${exe##*/} $(BIN)/; done
	@touch $(STAMP)

venv: $(STAMP)  ## create or reuse .venv

run: $(STAMP)  ## run the node graph for one default cycle and print its summary
	$(BIN)/vcable_bringup --ros-args --params-file config/vcable.yaml

test: $(STAMP)  ## run the test suite
	$(PYTEST)

# A busy loop keeps one core busy throughout; it is killed however the suite ends
# (pass, failure, Ctrl-C): the EXIT trap runs on every exit of the recipe's shell.
test-busy: $(STAMP)  ## run the test suite beside a CPU hog that keeps one core busy
	@$(BIN)/python -c 'while True: pass' & hog=$$!; \
	trap 'kill $$hog 2>/dev/null' EXIT; trap 'exit 130' INT TERM; \
	echo "[make] CPU hog (pid $$hog) on one core while the suite runs"; \
	$(PYTEST)

test-avx2: $(STAMP)  ## run the test suite on the AVX2 kernels (checks numpy and OpenBLAS took them)
	$(AVX2) $(BIN)/python test/support/dispatch.py
	$(AVX2) $(PYTEST)

lint: $(STAMP)  ## run ruff
	$(BIN)/ruff check .

bench: $(STAMP)  ## run the benchmarks, write docs/benchmarks.md
	$(BIN)/python -m benchmarks

bags: $(STAMP)  ## re-record the bags in bags/ from the running graph
	$(BIN)/python -m bags.record_all

clean:  ## remove the venv and build output
	rm -rf $(VENV) build install log *.egg-info
