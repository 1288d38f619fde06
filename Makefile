# One-command set-up, test and benchmark of the skin stack (README: make test).
SHELL := /bin/bash
.SHELLFLAGS := -e -o pipefail -c
.DEFAULT_GOAL := test

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
PACKAGES := skin_interfaces skin_model skin_ros skin_sim skin_driver skin_estimation skin_control skin_viz skin_bag skin_bringup skin_testing
# Rebuild the install space whenever a package file changes (added, edited or removed).
PACKAGE_FILES := $(shell find $(PACKAGES) -type f -not -path '*/__pycache__/*' -not -name '*.pyc' 2>/dev/null)
ENV := source tools/env.sh &&
PYTEST_ARGS ?=

.PHONY: foxglove-client setup test lint typecheck unit campaign network bench clean requirements chromium debian firmware flash demo paper soak reliability validate

setup: $(VENV)/.stamp install/.stamp build/numba/.stamp chromium firmware foxglove-client

# Debian's packages, in one apt call (two at once would fight over dpkg's lock): Chromium for
# skin_viz's browser test and tesseract to read the viewer's latency badge off its screenshot;
# gcc-avr, avr-libc, simavr and its headers, libelf and avrdude for skin_firmware; nftables for
# the split-graph tests' loss (this machine's kernel has no netem qdisc). Where this
# machine cannot install them (root and apt), set-up does not fail: the tests that need them
# skip, saying why.
DEBIAN_PACKAGES := chromium tesseract-ocr gcc-avr avr-libc binutils-avr simavr libsimavr-dev \
	libelf-dev avrdude nftables
debian:
	@{ test -x /usr/bin/chromium && test -x /usr/bin/tesseract && test -x /usr/bin/avr-gcc && \
	    test -f /usr/include/simavr/sim_avr.h && test -x /usr/bin/avrdude && \
	    test -x /usr/sbin/nft; } || \
	    { command -v apt-get > /dev/null && [ "$$(id -u)" = 0 ] && \
	    timeout 900 apt-get update -qq && DEBIAN_FRONTEND=noninteractive timeout 900 \
	    apt-get install -y -qq --no-install-recommends $(DEBIAN_PACKAGES); } || \
	    echo 'Debian packages not installed (needs root and apt): browser, firmware and split-graph tests will skip'

chromium: debian

# skin_firmware (issue 24): the bridge ELF and HEX files for the Uno and the Mega with their
# flash and RAM use, the simavr harness, and the host tests of framing and CRC (gcc).
firmware: debian
	@if test -x /usr/bin/avr-gcc && test -f /usr/include/simavr/sim_avr.h; then \
	    $(MAKE) --no-print-directory -C skin_firmware firmware harness test; \
	else echo 'skin_firmware not built (no gcc-avr or simavr): its tests will skip'; fi

# Flash the bridge onto an Uno: make flash PORT=/dev/ttyACM0 (skin_firmware/README.md).
PORT ?= /dev/ttyACM0
flash: debian
	$(MAKE) --no-print-directory -C skin_firmware flash PORT=$(PORT)

# Foxglove's own WebSocket client and ROS 2 decoder from npm, pinned by their lock file, for the
# live-server test of skin_viz (test/test_viz_graph.py). Without node or npm the test skips.
FOXGLOVE_CLIENT := skin_viz/test/foxglove_client
foxglove-client: build/foxglove_client/.stamp
build/foxglove_client/.stamp: $(FOXGLOVE_CLIENT)/package.json $(FOXGLOVE_CLIENT)/package-lock.json
	@mkdir -p $(@D)
	@if command -v npm > /dev/null; then \
	    cp $^ $(@D)/ && (cd $(@D) && timeout 600 npm ci --no-audit --no-fund --loglevel=error) && \
	    touch $@; \
	else echo 'npm is absent: the Foxglove client test will skip'; fi

# pip byte-compiles on one core; compileall -j 0 on all of them (50 s instead of 64 s here).
$(VENV)/.stamp: requirements.txt tools/fix_cmake_paths.py
	@test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --disable-pip-version-check --no-compile \
	    -r requirements.txt
	$(VENV)/bin/python -m compileall -q -j 0 $(VENV)/lib > /dev/null
	$(VENV)/bin/python tools/fix_cmake_paths.py
	@touch $(VENV)/COLCON_IGNORE
	@touch $@

# flock: engineers sharing a checkout never run two colcon builds into install/ at once. Then
# byte-compiled: setuptools skips it under PYTHONDONTWRITEBYTECODE, and every node process the
# tests start would compile the stack's modules again at import.
install/.stamp: $(VENV)/.stamp $(PACKAGE_FILES) Makefile
	$(ENV) flock .build.lock colcon --log-base log build --base-paths $(PACKAGES) \
	    --event-handlers console_direct- console_cohesion- status- summary+ \
	    --cmake-args -DBUILD_TESTING=OFF -Wno-dev
	$(VENV)/bin/python -m compileall -q -j 0 install > /dev/null
	@touch $@

# numba's machine code for the rod plant (PyElastica's kernels and skin_sim.rod_kernels) into
# NUMBA_CACHE_DIR (tools/env.sh): once from the install space, which the nodes import, and once
# from the sources, which pytest imports (numba keys its cache by the file). Without it each
# process that builds a rod would compile for about 20 s.
build/numba/.stamp: install/.stamp
	@mkdir -p $(@D)
	$(ENV) python -m skin_sim.rod
	$(ENV) PYTHONPATH=skin_sim:skin_model:$$PYTHONPATH python -m skin_sim.rod
	@touch $@

# Straight from the venv, not through tools/env.sh: they need no install space, and they may run
# while colcon writes it (make test).
lint: $(VENV)/.stamp
	$(VENV)/bin/ruff check .

typecheck: $(VENV)/.stamp
	$(VENV)/bin/mypy

# The browser test runs alone, after the rest: Chromium renders the viewer's WebGL in software,
# whose start-up needs tens of CPU seconds; beside the graph tests of the other worker it took
# over 150 s (and slowed their real-time plants), alone 17-65 s.
unit: setup
	$(ENV) pytest -m 'not soak and not browser and not campaign and not network' $(PYTEST_ARGS)
	$(ENV) pytest -n 0 -m browser $(PYTEST_ARGS)

# Set-up, lint and type check two at a time: pip's unpacking beside apt's, mypy beside colcon's
# build (about 30 s of a fresh machine's set-up); then the tests, which use both cores alone.
test:
	$(MAKE) -j2 --output-sync=target setup lint typecheck
	$(MAKE) unit

# The 2019 §V-B and §V-C findings as orderings, on the real-time plant (test/test_control_graph.py,
# marker campaign): four controllers' staircases on two materials and the two-segment stack, about
# 320 CPU s of the two cores, alone; and whole sessions (make demo's, the firmware's beside the
# sim's in test/test_session_graph.py). CI runs it after make test; not part of make test, which
# it would take past 12 minutes on this machine.
campaign: setup
	$(ENV) pytest -n 0 -m campaign $(PYTEST_ARGS)

# The graph split over two network namespaces on this machine (issue 25, test/test_netns_graph.py,
# needs root): alone, after make test in CI, so its processes neither slow make test's real-time
# plants (a rod graph beside it missed its pace once) nor add to its 12 minutes.
network: setup
	$(ENV) pytest -n 0 -m network $(PYTEST_ARGS)

bench: setup
	$(ENV) python bench/run.py

# The reliability soak, not part of make test: the two-segment stack on the simulator at 100 Hz for
# SKIN_SOAK_MINUTES (default 30) minutes; each node's memory, the loop latency and the bag's lost
# messages become the soak rows of the reliability table (make reliability).
soak: $(VENV)/.stamp install/.stamp
	$(ENV) pytest -n 0 -s -m soak test/test_reliability_soak.py $(PYTEST_ARGS)

# docs/reliability.md from the rows the reliability tests left in build/reliability/rows.json
# (make test, make soak, or a test file alone: its rows replaced, the others kept), stamped with
# the commit each row was measured at. The tests themselves write no tracked file.
reliability: $(VENV)/.stamp
	$(ENV) python -m skin_testing.reliability

# The README's quick start: the two-segment stack on the simulator, learned and tracked, with its
# bag, report and table in a new folder under sessions/; each on a DDS domain of its own. They
# need the venv and the build, not Chromium (only the browser test does).
SESSION := install/skin_bringup/lib/skin_bringup/session
DEMO_DOMAIN ?= 43
DEMO_ARGS ?=
demo: $(VENV)/.stamp install/.stamp
	$(ENV) ROS_DOMAIN_ID=$(DEMO_DOMAIN) $(SESSION) $(DEMO_ARGS)

# The 2019 comparison rerun on the simulator (about 10 minutes): sessions/paper-<date>-<time>/.
PAPER_DOMAIN ?= 44
paper: $(VENV)/.stamp install/.stamp
	$(ENV) ROS_DOMAIN_ID=$(PAPER_DOMAIN) $(SESSION) $$(pwd)/skin_bringup/config/paper.yaml

# Issue 23's validation campaign on the rod plant (sim.model: rod): config/validation's experiments
# over VALIDATE_SEEDS seeds each, as dask tasks (a LocalCluster of the cores, or
# VALIDATE_ARGS='--scheduler ADDRESS'), each session on its own ROS domain (110 up); writes
# docs/validation.md and keeps every session and bag under sessions/validate-<time>/.
VALIDATE_SEEDS ?= 20
VALIDATE_ARGS ?=
validate: $(VENV)/.stamp install/.stamp build/numba/.stamp
	$(ENV) install/skin_bringup/lib/skin_bringup/validate --seeds $(VALIDATE_SEEDS) $(VALIDATE_ARGS)

requirements: $(VENV)/.stamp
	$(VENV)/bin/python tools/freeze.py > requirements.txt

clean:
	rm -rf build install log
