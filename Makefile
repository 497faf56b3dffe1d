# spa-twin: one command sets up and runs (`make run`) or tests (`make test`).
#
# The set-up installs the exact versions in requirements.lock (every runtime and dev package,
# transitive ones included) and builds the packages that come as source (sfepy) with the exact
# build tools in build-constraints.txt, so that no new release of anything changes an install.
# `make lock` refreshes the lock from pyproject.toml's ranges (README: "Refreshing the lock").
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.lock
BUILD_CONSTRAINTS := build-constraints.txt
PIP_VERSION := 26.3.1
UV_VERSION := 0.13.8
# The CPU build of torch lies here on this project's machines (see README).
TORCH_WHEELS ?= /opt/wheels
# Runtime libraries the gmsh wheel links against (measured with ldd on a bare Debian).
GMSH_LIBS := libglu1-mesa libgl1 libglx0 libopengl0 libglvnd0 libxcursor1 libxft2 libxinerama1 \
	libxrender1 libxfixes3 libxext6 libx11-6 libxcb1 libfontconfig1 libfreetype6 libgomp1

.PHONY: setup preflight syslibs browser run test test-slow bench bench-quick lint lock clean

setup: preflight syslibs $(STAMP)

# One line and exit 2 for each thing a new machine can lack, with the command that fixes it.
preflight:
	@$(PY) -c pass >/dev/null 2>&1 || { \
	  echo "setup: $(PY) does not run; install Python >= 3.11 (Debian: apt-get install -y python3 python3-venv python3-dev), or run make PY=/path/to/python3.11"; exit 2; }
	@$(PY) -c 'import sys; sys.exit(sys.version_info < (3, 11))' || { \
	  echo "setup: Python >= 3.11 is needed, $(PY) is $$($(PY) -c 'import platform; print(platform.python_version())'); install it (Debian: apt-get install -y python3.11 python3.11-venv python3.11-dev) and run: make PY=python3.11 $(MAKECMDGOALS)"; exit 2; }
	@$(PY) -c 'import venv, ensurepip' 2>/dev/null || { \
	  echo "setup: $(PY) has no venv/ensurepip module; install it (Debian: apt-get install -y python3-venv)"; exit 2; }
	@test -f "$$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["include"])')/Python.h" || { \
	  echo "setup: the Python headers (Python.h) are missing, needed to build sfepy; install them (Debian: apt-get install -y python3-dev)"; exit 2; }
	@command -v cc >/dev/null 2>&1 || command -v gcc >/dev/null 2>&1 || { \
	  echo "setup: no C compiler (cc/gcc), needed to build sfepy from source; install one (Debian: apt-get install -y build-essential)"; exit 2; }
	@test -f $(LOCK) || { \
	  echo "setup: $(LOCK) is missing; restore it (git checkout -- $(LOCK)) or regenerate it (make lock)"; exit 2; }
	@test -f $(BUILD_CONSTRAINTS) || { \
	  echo "setup: $(BUILD_CONSTRAINTS) is missing (sfepy's pinned build tools); restore it: git checkout -- $(BUILD_CONSTRAINTS)"; exit 2; }

syslibs:
	@missing=""; for p in $(GMSH_LIBS); do \
	  dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ]; then \
	    echo "installing gmsh runtime libraries:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else \
	    echo "setup: gmsh needs system libraries; run: sudo apt-get install -y$$missing"; exit 2; \
	  fi; \
	fi

$(STAMP): pyproject.toml $(LOCK) $(BUILD_CONSTRAINTS)
	test -d $(VENV) || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q pip==$(PIP_VERSION)
	$(BIN)/pip install -q --build-constraint $(BUILD_CONSTRAINTS) -r $(LOCK)
	$(BIN)/pip install -q --no-deps --build-constraint $(BUILD_CONSTRAINTS) -e .
	$(BIN)/pip check
	touch $(STAMP)

run: setup
	$(BIN)/spatwin study generalisation --quick --out out/generalisation

test: setup
	$(BIN)/python -m pytest -q

test-slow: setup browser
	$(BIN)/python -m pytest -q -m slow

# Debian's Chromium and its driver, for the dashboard test in the slow set (as root).
browser:
	@if ! command -v chromedriver >/dev/null 2>&1; then \
	  if [ "$$(id -u)" = "0" ]; then \
	    echo "installing chromium and chromium-driver (dashboard test)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null; \
	  else \
	    echo "setup: the dashboard test needs a browser; run: sudo apt-get install -y chromium chromium-driver (it skips otherwise)"; \
	  fi; \
	fi

bench: setup
	$(BIN)/python benchmarks/run_all.py

bench-quick: setup
	$(BIN)/python benchmarks/run_all.py --quick

lint: setup
	$(BIN)/ruff check .

# Re-resolve pyproject.toml's ranges (runtime + dev) into the lock with uv; review the diff.
lock:
	test -x .cache/lock-tools/bin/uv || { $(PY) -m venv .cache/lock-tools && \
	  .cache/lock-tools/bin/pip install -q uv==$(UV_VERSION); }
	.cache/lock-tools/bin/uv pip compile pyproject.toml --extra dev --python-version 3.11 \
	  $(if $(wildcard $(TORCH_WHEELS)),--find-links $(TORCH_WHEELS)) \
	  --build-constraints $(BUILD_CONSTRAINTS) --custom-compile-command "make lock" --quiet -o $(LOCK)

clean:
	rm -rf $(VENV) .cache out
