# Quick start on a fresh Debian machine: `make demo` (the paper's experiments) and
# `make test` (the whole test suite). Both install what is missing first.
PYTHON ?= python3
APT_PACKAGES := build-essential cmake libcgal-dev libgmp-dev libmpfr-dev libboost-dev \
                libegl1 libegl-mesa0 libgl1-mesa-dri
OUT ?= out

.PHONY: all deps install dev demo test test-fast bench clean

all: test

deps:
	@if ! dpkg -s $(APT_PACKAGES) >/dev/null 2>&1; then \
	  echo "installing system packages: $(APT_PACKAGES)"; \
	  apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y $(APT_PACKAGES); \
	fi

install: deps
	$(PYTHON) -m pip install --quiet ".[test,plot]"

# Developer build: the core compiled in place (python/anisoadapt/_core*.so), no install;
# use with PYTHONPATH=python. Incremental rebuilds take seconds.
DEV_BUILD ?= build/dev
dev: deps
	cmake -S . -B $(DEV_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=Release \
	  -DCMAKE_INTERPROCEDURAL_OPTIMIZATION=OFF -DCMAKE_CXX_COMPILER_LAUNCHER=ccache \
	  -DSKBUILD_PROJECT_NAME=anisoadapt -DSKBUILD_PROJECT_VERSION=0.1.0 \
	  -Dpybind11_DIR=$$($(PYTHON) -m pybind11 --cmakedir) $(DEV_CMAKE_ARGS) >/dev/null
	cmake --build $(DEV_BUILD)
	@# replaced by rename, so running processes keep the old file
	for so in $(DEV_BUILD)/_core*.so; do cp $$so python/anisoadapt/.tmp.so && mv python/anisoadapt/.tmp.so python/anisoadapt/$$(basename $$so); done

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
