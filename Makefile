# abgs_ros from a plain checkout: make, python3 (3.11: the ROS 2 wheels are cp311)
# and pip are all it needs. Everything lands in .venv/ (ROS 2 Kilted from PyPI).
#
#   make            = make venv
#   make venv       .venv with the exact versions and hashes of requirements.lock;
#                   LOCK=0: the newest versions requirements.txt allows instead
#   make lock       regenerate requirements.lock from requirements.txt (uv, which
#                   it installs itself into .venv/lock-tools); UPGRADE=1 to move
#                   every pin to the newest release, else the current pins stay
#                   wherever requirements.txt still allows them
#   make lock-check the installed versions equal requirements.lock (test/test_lock.py)
#   make demo       compare runs into runs/demo
#   make test       pytest test/ (in a private network namespace when possible),
#                   on TEST_JOBS workers (pytest-xdist, a test file per worker;
#                   TEST_JOBS=0: one process); TESTS=test/test_x.py PYTEST_ARGS=-x
#                   to narrow it
#   make bench      performance figures
#   make clean      remove .venv, build outputs and runs/demo
#
# The venv is (re)installed when requirements.lock (LOCK=0: requirements.txt),
# setup.py, setup.cfg or package.xml change (stamp file .venv/.abgs-installed,
# .venv/.abgs-installed-unlocked for LOCK=0).

SHELL := /bin/bash
.DEFAULT_GOAL := venv

# the ROS 2 wheels on PyPI are built for CPython 3.11: prefer that interpreter
PYTHON ?= $(shell command -v python3.11 2>/dev/null || command -v python3 2>/dev/null || echo python3)
VENV   ?= .venv
VPY    := $(VENV)/bin/python
PIP    := $(VPY) -m pip --disable-pip-version-check --no-input
SCRIPTS := abgs plant slip_controller steering_controller recorder replay
PYTEST_ARGS ?=
# Two workers on two cores: half of the suite's wall time is tests waiting (DDS
# leases, timeouts, a stopped recorder), which the other worker fills. Files, not
# tests, are dealt out (--dist loadfile): a module's fixtures (the runs they share)
# are made once.
TEST_JOBS ?= 2
TESTS ?= test
# set NETNS=0 to run the tests in the host's network namespace
NETNS ?= 1

# LOCK=1 (default): install requirements.lock, every distribution pinned to one
# version and checked against its sha256 hashes, so that every machine and CI get
# the same bits. LOCK=0: let pip resolve requirements.txt afresh (no pins), e.g.
# to try newer releases before `make lock UPGRADE=1`. Each mode has its stamp, so
# switching modes reinstalls; give LOCK=0 to every make call (or export it) to
# keep an unlocked venv, since a plain `make test` syncs it back to the lock.
LOCK ?= 1
LOCKFILE := requirements.lock
ifeq ($(LOCK),0)
STAMP      := $(VENV)/.abgs-installed-unlocked
OTHER_STAMP := $(VENV)/.abgs-installed
REQS       := requirements.txt
else
STAMP      := $(VENV)/.abgs-installed
OTHER_STAMP := $(VENV)/.abgs-installed-unlocked
REQS       := requirements.txt $(LOCKFILE)
endif

# `make lock`: uv (a pinned release, so that the lock's format does not drift)
# in a venv of its own inside .venv (already git-ignored, removed by make clean),
# never in the project's venv, whose contents must be the lock's alone. The lock
# is resolved for the platform the ROS 2 wheels are built for, whatever machine
# runs `make lock`.
UV_VERSION    ?= 0.13.15
LOCK_VENV     ?= $(VENV)/lock-tools
UV            := $(LOCK_VENV)/bin/uv
UV_STAMP      := $(LOCK_VENV)/.uv-$(UV_VERSION)
LOCK_PYTHON   ?= 3.11
LOCK_PLATFORM ?= x86_64-manylinux_2_28
UPGRADE       ?=

# requirements.txt's requirement lines (comments, blanks and surrounding spaces
# left out), hashed: the lock's header records the digest it was made from, and
# a locked `make venv` refuses a lock that is older than requirements.txt's
# content. test/test_lock.py computes the same digest.
REQS_DIGEST = sed -e 's/\#.*//' -e 's/^[[:space:]]*//' -e 's/[[:space:]]*$$//' -e '/^$$/d' requirements.txt | sha256sum | cut -d' ' -f1

# $(call make-venv,DIR): a venv in DIR with pip in it, from $(PYTHON). Where
# Debian's python3-venv (ensurepip) is missing: a venv without pip, and the
# system pip installs pip into it. One shell line (the recipes run it under set -e).
define make-venv
if [ ! -x "$(1)/bin/python" ]; then \
  echo "make: creating $(1) with $(PYTHON) ($$($(PYTHON) --version 2>&1))"; \
  case "$$($(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])')" in \
    3.11) ;; \
    *) echo "make: warning: $(PYTHON) is not CPython 3.11; the ROS 2 wheels need 3.11 (set PYTHON=...)" >&2;; \
  esac; \
  if ! $(PYTHON) -m venv "$(1)" 2>/dev/null; then \
    echo "make: '$(PYTHON) -m venv' failed (no ensurepip?); trying --without-pip + system pip" >&2; \
    rm -rf "$(1)"; \
    $(PYTHON) -m venv --without-pip "$(1)"; \
    $(PYTHON) -m pip --disable-pip-version-check --python "$(1)/bin/python" install pip \
      || { echo "make: cannot put pip into $(1); install python3-venv or python3-pip" >&2; rm -rf "$(1)"; exit 1; }; \
  fi; \
fi
endef

.PHONY: venv lock lock-check lint format demo test bench clean reproduce

venv: $(STAMP)

# 1. the interpreter (make-venv above).
# 2. the third-party distributions. Locked (default): requirements.lock, after
#    checking that it was made from requirements.txt as it is now; pip's
#    --require-hashes refuses any file whose sha256 is not in the lock and any
#    distribution the lock does not pin, so nothing unlisted slips in. The lock
#    names no index: pip uses whatever index or mirror it is configured with.
#    LOCK=0: requirements.txt, resolved afresh.
# 3. this package, editable (pip's PEP 660 path), --no-deps so that step 2 alone
#    decides what is installed: .venv/bin/abgs and the node scripts are written by
#    pip from the entry points, so setup.cfg's [install] install_scripts
#    (lib/abgs_ros, for colcon/ros2 run) does not apply, and the code is this
#    tree's: edits need no reinstall.
# 4. the compiled kernels (abgs_ros/jit.py) into numba's cache, so that no run
#    or node pays the first compile (about 7 s).
$(STAMP): $(REQS) setup.py setup.cfg package.xml
	@set -e; $(call make-venv,$(VENV))
ifeq ($(LOCK),0)
	$(PIP) install -r requirements.txt
else
	@want="$$(sed -n 's/^# requirements.txt sha256: \([0-9a-f]*\)$$/\1/p' $(LOCKFILE))"; \
	have="$$($(REQS_DIGEST))"; \
	if [ "$$want" != "$$have" ]; then \
	  echo "make: $(LOCKFILE) was not made from this requirements.txt (digest $${want:-none} != $$have):" >&2; \
	  echo "make: run 'make lock' (and commit $(LOCKFILE)), or 'make venv LOCK=0' for an unlocked venv" >&2; \
	  exit 1; \
	fi
	$(PIP) install --require-hashes -r $(LOCKFILE)
endif
	$(PIP) install --no-deps -e .
	$(VPY) -m abgs_ros.jit
	@for s in $(SCRIPTS); do \
	  test -x "$(VENV)/bin/$$s" || { echo "make: $(VENV)/bin/$$s was not installed" >&2; exit 1; }; \
	done
	@rm -f $(OTHER_STAMP)
	@touch $@
	@echo "make: $(VENV) ready, $(if $(filter 0,$(LOCK)),unlocked (requirements.txt),locked ($(LOCKFILE))) ($(VENV)/bin/abgs -> $(CURDIR))"

# a checkout without the lock: say how to get one, rather than make's "No rule"
$(LOCKFILE):
	@echo "make: $(LOCKFILE) is missing: run 'make lock', or 'make venv LOCK=0' for an unlocked venv" >&2; exit 1

# requirements.lock from requirements.txt: uv pip compile with the sha256 of
# every file of every pinned release (wheels for all platforms and the sdist, so
# pip may take whichever suits), resolved for CPython $(LOCK_PYTHON) on
# $(LOCK_PLATFORM), the ROS 2 wheels' platform. Extras (ros-rclpy[fastrtps])
# come out as the plain distributions they pull in, each pinned and hashed, as
# pip's hash mode needs. The existing lock is uv's starting point: pins stay put
# unless requirements.txt no longer allows them, or UPGRADE=1. uv reads no
# pip.conf: it asks PyPI, or $$UV_DEFAULT_INDEX, or else $$PIP_INDEX_URL if set;
# no index URL is written into the lock (uv leaves them out unless asked).
lock: $(UV_STAMP)
	@set -e; tmp="$(LOCKFILE).tmp"; \
	trap 'rm -f "$$tmp" "$$tmp.new"' EXIT; \
	if [ -f $(LOCKFILE) ]; then cp $(LOCKFILE) "$$tmp"; fi; \
	index="$${UV_DEFAULT_INDEX:-$${PIP_INDEX_URL:-}}"; \
	$(UV) pip compile requirements.txt --quiet --no-header --generate-hashes \
	  --python-version $(LOCK_PYTHON) --python-platform $(LOCK_PLATFORM) \
	  $${index:+--default-index "$$index"} $(if $(filter-out 0,$(UPGRADE)),--upgrade) \
	  --output-file "$$tmp" >/dev/null; \
	{ echo "# $(LOCKFILE): every distribution requirements.txt pulls in, at one version each,"; \
	  echo "# with the sha256 of each of its files on the index. Made by 'make lock' (uv"; \
	  echo "# $(UV_VERSION) pip compile --generate-hashes) for CPython $(LOCK_PYTHON) on $(LOCK_PLATFORM);"; \
	  echo "# do not edit by hand. Installed by 'make venv' as"; \
	  echo "#   pip install --require-hashes -r $(LOCKFILE)"; \
	  echo "# requirements.txt sha256: $$($(REQS_DIGEST))"; \
	  cat "$$tmp"; } > "$$tmp.new"; \
	mv "$$tmp.new" $(LOCKFILE); \
	echo "make: $(LOCKFILE): $$(grep -c '^[A-Za-z0-9]' $(LOCKFILE)) distributions pinned"

# uv, from PyPI through pip as configured, into its own venv (see LOCK_VENV)
$(UV_STAMP):
	@set -e; $(call make-venv,$(LOCK_VENV))
	$(LOCK_VENV)/bin/python -m pip --disable-pip-version-check --no-input install "uv==$(UV_VERSION)"
	@rm -f $(LOCK_VENV)/.uv-*
	@touch $@

# every distribution of requirements.lock installed in .venv at its locked version,
# nothing else besides pip and abgs_ros (test/test_lock.py, outside any netns)
lock-check: $(STAMP)
	$(VPY) -m pytest -q -p no:cacheprovider test/test_lock.py

# The main job: the default scenario through the node graph (four processes, bag
# written), then the in-process comparison of scenarios x modes.
demo: $(STAMP)
	@rm -rf runs/demo/graph
	$(VENV)/bin/abgs run --engine graph --scenario brake_in_turn_dry --mode integrated --out runs/demo/graph
	@echo
	@echo "bag: runs/demo/graph  (metadata.yaml, graph_0.mcap, metrics.json)"
	@echo "  replay it:  $(VENV)/bin/abgs replay runs/demo/graph --rate 1"
	@echo "  report it:  $(VENV)/bin/abgs report runs/demo/graph --out runs/demo/report"
	@echo "  echo it:    $(VENV)/bin/abgs topic echo wheel_speeds   (while it replays)"
	@echo
	$(VENV)/bin/abgs compare --scenarios straight_dry,straight_wet,brake_in_turn_dry,brake_in_turn_wet,split_mu \
	  --modes none,abs,steer,integrated --out runs/demo/compare

reproduce: $(STAMP)
	$(VENV)/bin/python scripts/reproduce.py --out docs

bench: $(STAMP)
	$(VENV)/bin/abgs bench

# pytest's exit 5 ("no tests collected") is reported and turned into success;
# any other non-zero status fails. Tests that start nodes then cannot reach
# anything but this namespace's loopback: `unshare --net` (root) gives a fresh
# network namespace, lo is brought up (ip, else python), and pytest runs there.
# Without unshare (or NETNS=0) pytest runs in the host namespace; the tests
# still keep DDS on localhost and use ROS domains of their own.
# The lint gate: ruff (lint and format check, ruff.toml) over the tree, mypy
# (mypy.ini) over the layers without rclpy. `make test` runs it first, so a
# violation fails CI; `make format` rewrites the tree.
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

format: $(STAMP)
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

test: $(STAMP) lint
	@set -o pipefail; \
	LO_UP='if command -v ip >/dev/null 2>&1; then ip link set lo up; else $(abspath $(VPY)) -m abgs_ros.ros.transport.env lo-up; fi'; \
	RUN='$(abspath $(VPY)) -m pytest -q -n $(TEST_JOBS) --dist loadfile $(PYTEST_ARGS) $(TESTS)'; \
	if [ "$(NETNS)" != 0 ] && command -v unshare >/dev/null 2>&1 && unshare --net true 2>/dev/null; then \
	  echo "make test: private network namespace (unshare --net), loopback only"; \
	  unshare --net sh -c "$$LO_UP && exec $$RUN"; status=$$?; \
	else \
	  echo "make test: no private network namespace (unshare --net unavailable or NETNS=0); host namespace, DDS localhost-only"; \
	  sh -c "exec $$RUN"; status=$$?; \
	fi; \
	if [ $$status -eq 5 ]; then echo "make test: pytest collected no tests"; status=0; fi; \
	exit $$status

# runs/ other than the demo's are left alone
clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache runs/demo
	find . -path ./.git -prune -o -name __pycache__ -type d -prune -exec rm -rf {} +
