# gridwalk: `make demo` runs the paper's 4x4 example end to end, `make test` runs every test.
# Both set up what they need on a fresh Debian machine: apt packages (when missing) and a venv at .venv.

PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
include firmware/toolchain.mk  # APT_PKGS: the Debian packages, stated there once
SUDO    := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: demo test apt venv bench bench-link clean

# Installs the toolchain only when a piece of it is missing (dpkg knows).
apt:
	@missing=$$(for p in $(APT_PKGS); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	if [ -n "$$missing" ]; then \
	  echo "installing: $$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

$(BIN)/gridwalk: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q -e '.[test]'
	@touch $@

venv: $(BIN)/gridwalk

demo: apt venv
	$(BIN)/gridwalk run examples/paper_4x4.toml --out runs/paper
	$(BIN)/gridwalk firmware build runs/paper
	$(BIN)/gridwalk firmware sim runs/paper
	$(BIN)/gridwalk twin runs/paper --firmware
	$(BIN)/gridwalk report runs/paper

test: apt venv
	$(BIN)/python -m pytest tests

bench: venv
	$(BIN)/python bench/bench_run.py
	$(BIN)/python bench/bench_maps.py
	$(BIN)/python bench/bench_scale.py
	$(BIN)/python bench/bench_twin.py

# 1000 fault-injected streams into the virtual robot (about an hour on 2 cores; docs/benchmarks.md)
bench-link: apt venv
	$(BIN)/python bench/bench_link.py --runs 1000

clean:
	rm -rf runs build firmware/build .pytest_cache .hypothesis
