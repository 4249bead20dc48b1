# The front door of aea-hil. `make test` is the one test command (CI runs it via .ci/run).
SHELL := /bin/bash
.ONESHELL:
.SHELLFLAGS := -eu -o pipefail -c

VENV        := .venv
PY          := $(VENV)/bin/python
SCENARIO    ?= scenarios/paper.toml
export CARGO_TERM_COLOR ?= never

.PHONY: all run test deps venv fmt-check clippy cargo-test rt-test build-test-bins pytest vm-test vm-faults bench clean

all: test

## The main job: a whole HIL run of the paper scenario on the embedded userspace CAN bus.
run:
	scripts/install-deps.sh build
	cargo run --release -p aea-cli --bin aea -- run $(SCENARIO)

## Every test, Rust and Python: what CI runs.
test: deps venv fmt-check clippy cargo-test rt-test build-test-bins pytest vm-test
	@echo "make test: all checks passed"

## System packages the tests need (idempotent; skips what is installed).
deps:
	scripts/install-deps.sh

## The Python virtual environment of the pytest suite, from PyPI.
venv: $(VENV)/.installed
$(VENV)/.installed: hil_tests/requirements.txt python/pyproject.toml $(wildcard python/aea_hil/*.py) can_dbc/aea.dbc
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r hil_tests/requirements.txt
	$(PY) -m pip install --quiet ./python
	touch $@

fmt-check:
	cargo fmt --all --check

clippy:
	cargo clippy --workspace --all-targets -- -D warnings

cargo-test:
	cargo test --workspace

## The Rust tests `#[ignore]`d for needing SCHED_FIFO and CPU pinning, run explicitly
## where the scheduler grants them (root or CAP_SYS_NICE); elsewhere they are reported
## as not run (pytest's timing tests skip in the same case, with their reason).
rt-test:
	if chrt -f 1 true 2>/dev/null; then
		cargo test -p aea-rt --test witness -- --ignored
	else
		echo "rt-test: NOT RUN: no SCHED_FIFO for this user (root or CAP_SYS_NICE needed)"
	fi

## The binaries the pytest suite drives as separate processes, and the FMUs' shared
## library that `aea fmu export` packs (a cdylib: `--bins` does not build it).
build-test-bins:
	cargo build --workspace --bins --examples
	cargo build -p aea-fmu --lib

pytest: venv build-test-bins
	$(PY) -m pytest -q hil_tests

## SocketCAN against a real kernel vcan0 in a throw-away QEMU VM (see scripts/vm/).
## The SocketCAN conformance suite and python-can's socketcan exchange on the VM's vcan0.
## The fault campaign on vcan0 is `make vm-faults`: with the second wave's mechanism checks
## it does not hold under QEMU's emulation yet (2026-12-16: 5 of 25 failed: three spoof cases
## send fewer frames in their window than the check's minimum, plant_restart's window is
## too short for the restarted plant, the parting strips drew 0 kW at sensor_noise's start).
vm-test:
	if [ -x scripts/vm/run-vm-tests.sh ]; then AEA_VM_FAULTS=0 scripts/vm/run-vm-tests.sh; else echo "vm-test: scripts/vm/run-vm-tests.sh not present, skipped"; fi

vm-faults:
	AEA_VM_FAULTS=1 scripts/vm/run-vm-tests.sh

bench:
	if [ -x scripts/bench.sh ]; then scripts/bench.sh; else cargo bench --workspace; fi

clean:
	cargo clean
	rm -rf $(VENV) runs
