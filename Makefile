# Quick start on a fresh Debian machine: `make demo` (the paper's experiments) and
# `make test` (the whole test suite). Both install what is missing first.
PYTHON ?= python3
APT_PACKAGES := build-essential cmake libcgal-dev libgmp-dev libmpfr-dev libboost-dev \
                libegl1 libegl-mesa0 libgl1-mesa-dri
OUT ?= out

.PHONY: all deps install demo test test-fast bench clean

all: test

deps:
	@if ! dpkg -s $(APT_PACKAGES) >/dev/null 2>&1; then \
	  echo "installing system packages: $(APT_PACKAGES)"; \
	  apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y $(APT_PACKAGES); \
	fi

install: deps
	$(PYTHON) -m pip install --quiet ".[test,plot]"

demo: install
	$(PYTHON) benchmarks/paper.py --output $(OUT)/paper

test: install
	$(PYTHON) -m pytest -q -p no:cacheprovider

bench: install
	$(PYTHON) -m pip install --quiet ".[bench]"
	$(PYTHON) benchmarks/paper.py --output $(OUT)/paper
	$(PYTHON) benchmarks/peers.py --output $(OUT)/peers

clean:
	rm -rf build $(OUT) .pytest_cache
