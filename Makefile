# spa-twin: one command sets up and runs (`make run`) or tests (`make test`).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Runtime libraries the gmsh wheel links against (measured with ldd on a bare Debian).
GMSH_LIBS := libglu1-mesa libgl1 libglx0 libopengl0 libglvnd0 libxcursor1 libxft2 libxinerama1 \
	libxrender1 libxfixes3 libxext6 libx11-6 libxcb1 libfontconfig1 libfreetype6 libgomp1

.PHONY: setup syslibs run test test-slow bench lint clean

setup: syslibs $(STAMP)

syslibs:
	@missing=""; for p in $(GMSH_LIBS); do \
	  dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ]; then \
	    echo "installing gmsh runtime libraries:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else \
	    echo "gmsh needs these system libraries; run as root:"; \
	    echo "  sudo apt-get install -y$$missing"; exit 1; \
	  fi; \
	fi

$(STAMP): pyproject.toml
	test -d $(VENV) || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

run: setup
	$(BIN)/spatwin study generalisation --quick --out out/generalisation

test: setup
	$(BIN)/python -m pytest -q

test-slow: setup
	$(BIN)/python -m pytest -q -m slow

bench: setup
	$(BIN)/python benchmarks/run_all.py

lint: setup
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) .cache out
