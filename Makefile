# Quick start on a fresh Debian machine: `make demo` (the paper's experiments) and
# `make test` (the whole test suite). Both install what is missing first.
PYTHON ?= python3
# freefem++: BAMG (ffbamg), the second peer of the tests and benchmarks beside MMG2D.
# libglu1-mesa ... libgomp1: the shared libraries that the gmsh wheel's libgmsh links to.
# openmpi-bin: mpirun and Open MPI's libmpi, which the mpi4py wheel loads (anisoadapt.parallel).
APT_PACKAGES := build-essential cmake libcgal-dev libgmp-dev libmpfr-dev libboost-dev \
                libegl1 libegl-mesa0 libgl1-mesa-dri freefem++ \
                libglu1-mesa libgl1 libxcursor1 libxft2 libxinerama1 libxrender1 libfontconfig1 libgomp1 \
                openmpi-bin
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
	  -DCMAKE_INTERPROCEDURAL_OPTIMIZATION=OFF \
	  $$(command -v ccache >/dev/null && echo -DCMAKE_CXX_COMPILER_LAUNCHER=ccache) \
	  -DSKBUILD_PROJECT_NAME=anisoadapt -DSKBUILD_PROJECT_VERSION=0.1.0 \
	  -Dpybind11_DIR=$$($(PYTHON) -m pybind11 --cmakedir) $(DEV_CMAKE_ARGS) >/dev/null
	cmake --build $(DEV_BUILD)
	@# replaced by rename, so running processes keep the old file
	for so in $(DEV_BUILD)/_core*.so; do cp $$so python/anisoadapt/.tmp.so && mv python/anisoadapt/.tmp.so python/anisoadapt/$$(basename $$so); done

demo: install
	$(PYTHON) benchmarks/paper.py --output $(OUT)/paper

# ANISOADAPT_REQUIRE_MPI: the MPI tests fail, not skip, if mpirun or mpi4py is missing.
test: install
	ANISOADAPT_REQUIRE_MPI=1 $(PYTHON) -m pytest -q -p no:cacheprovider

bench: install
	$(PYTHON) -m pip install --quiet ".[bench]"
	$(PYTHON) benchmarks/paper.py --output $(OUT)/paper
	$(PYTHON) benchmarks/peers.py --output $(OUT)/peers
	@# norms.py checks issue 17's bars, not all met yet: its failures do not stop the target
	-$(PYTHON) benchmarks/norms.py --output $(OUT)/norms

clean:
	rm -rf build $(OUT) .pytest_cache

# Sanitizer build: the core with -fsanitize=address,undefined (ANISOADAPT_SANITIZE) in its
# own build dir, run from its own package folder (the python sources plus that .so, so
# python/anisoadapt/ keeps the release core), libasan and libubsan preloaded into python
# (a sanitized extension needs the runtime loaded first). Checks that the sanitized core
# is the one imported, runs SAN_TESTS (default: the whole suite; CI passes a short
# subset) with leak detection off (python itself leaks at exit), then, unless
# SAN_LEAK_CALLS=0, LeakSanitizer on SAN_LEAK_CALLS remesh calls (benchmarks/leak.py
# --lsan: the leaks at exit after 10 and after SAN_LEAK_CALLS calls must be the same, and
# none may come from the core). Any ASan/UBSan report fails the target.
SAN_BUILD ?= build/asan
SAN_PKG := $(SAN_BUILD)/pkg
SAN_TESTS ?= tests
SAN_PYTEST_ARGS ?= -q -p no:cacheprovider -x
SAN_LEAK_CALLS ?= 100
SAN_LEAK_ELEMENTS ?= 5000
SAN_PRELOAD = $$($(CXX) -print-file-name=libasan.so):$$($(CXX) -print-file-name=libubsan.so)
SAN_ENV = PYTHONPATH=$(SAN_PKG) PYTHONMALLOC=malloc OPENBLAS_NUM_THREADS=1
# Reports go to files (pytest's capture would swallow an aborting process's stderr);
# allocator_may_return_null: an absurd allocation is numpy's MemoryError, as without ASan.
SAN_LOG := $(abspath $(OUT))/sanitize
SAN_RUN = $(SAN_ENV) LD_PRELOAD=$(SAN_PRELOAD) \
          ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:allocator_may_return_null=1:log_path=$(SAN_LOG)/asan \
          UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1:log_path=$(SAN_LOG)/ubsan
.PHONY: sanitize
sanitize: deps
	cmake -S . -B $(SAN_BUILD) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DANISOADAPT_SANITIZE=ON \
	  -DCMAKE_INTERPROCEDURAL_OPTIMIZATION=OFF \
	  $$(command -v ccache >/dev/null && echo -DCMAKE_CXX_COMPILER_LAUNCHER=ccache) \
	  -DSKBUILD_PROJECT_NAME=anisoadapt -DSKBUILD_PROJECT_VERSION=0.1.0 \
	  -Dpybind11_DIR=$$($(PYTHON) -m pybind11 --cmakedir) >/dev/null
	cmake --build $(SAN_BUILD)
	rm -rf $(SAN_PKG) && mkdir -p $(SAN_PKG)/anisoadapt
	cp python/anisoadapt/*.py python/anisoadapt/*.pyi $(SAN_BUILD)/_core*.so $(SAN_PKG)/anisoadapt/
	$(SAN_RUN) $(PYTHON) -c "import os, anisoadapt._core as c; \
	  maps = open('/proc/self/maps').read(); \
	  assert os.path.realpath(c.__file__).startswith(os.path.realpath('$(SAN_PKG)')), c.__file__; \
	  assert 'libasan' in maps and 'libubsan' in maps, 'sanitizer runtimes not loaded'; \
	  print('sanitized core:', c.__file__)"
	rm -rf $(SAN_LOG) && mkdir -p $(SAN_LOG)
	$(SAN_RUN) $(PYTHON) -m pytest $(SAN_PYTEST_ARGS) $(SAN_TESTS) || { cat $(SAN_LOG)/* 2>/dev/null; exit 1; }
	@# warnings (a refused absurd allocation) are shown; an error or a runtime-error report fails
	@cat $(SAN_LOG)/* 2>/dev/null || true
	@if grep -lE "ERROR: (Address|Leak)Sanitizer|runtime error:" $(SAN_LOG)/* 2>/dev/null; then \
	  echo "sanitizer reports above"; exit 1; fi
	@echo "no ASan/UBSan report from $(SAN_TESTS)"
	if [ "$(SAN_LEAK_CALLS)" -gt 0 ]; then \
	  $(SAN_ENV) $(PYTHON) benchmarks/leak.py --lsan $(SAN_PRELOAD) --calls $(SAN_LEAK_CALLS) \
	    --elements $(SAN_LEAK_ELEMENTS) --output $(OUT)/leak-asan; fi
