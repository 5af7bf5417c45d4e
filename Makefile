# roughgas -- top-level build.  `make run` and `make test` do all the set-up on a fresh Debian
# machine: libgsl-dev through apt-get (when root), Python packages into .venv through pip.

SHELL := /bin/bash
.DEFAULT_GOAL := help

CC      ?= cc
PYTHON  ?= python3
BUILD   := build
VENV    := .venv
VPY     := $(VENV)/bin/python

# -ffp-contract=off: no fused multiply-adds behind the source's back, so every build (scalar or
# vector scan, any -march) computes the same trajectory bit for bit (kernel/src/scan.h)
WARN    := -std=c11 -ffp-contract=off -Wall -Wextra -Wshadow -Wconversion -Werror
# -O2 measured ~10 % faster than -O3 on the event loop (smooth2916: 0.92 vs 0.83 M collisions/s)
OPT     ?= -O2 -march=native -fno-math-errno
CFLAGS_KERNEL := $(WARN) $(OPT) -fPIC -D_POSIX_C_SOURCE=200809L -Ikernel/include -Ikernel/src
SAN     := -O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all
LIBS    := -lgsl -lgslcblas -lm -lpthread

KERNEL_SRC := $(wildcard kernel/src/*.c)
KERNEL_HDR := $(wildcard kernel/include/*.h kernel/src/*.h)
KERNEL_OBJ := $(patsubst kernel/src/%.c,$(BUILD)/obj/%.o,$(KERNEL_SRC))
SAN_OBJ    := $(patsubst kernel/src/%.c,$(BUILD)/san/%.o,$(KERNEL_SRC))
CTEST_SRC  := $(wildcard tests/kernel/test_*.c)
CTESTS     := $(patsubst tests/kernel/%.c,$(BUILD)/tests/%,$(CTEST_SRC))
SANTESTS   := $(patsubst tests/kernel/%.c,$(BUILD)/san-tests/%,$(CTEST_SRC))
CTEST_HDR  := $(wildcard tests/kernel/*.h)
GSL_HDR    := /usr/include/gsl/gsl_rng.h

.PHONY: reproduce reproduce-quick docker help deps browser kernel venv run run-kernel test test-kernel test-scalar test-bench-ab test-python check bench bench-n1e7 bench-ab validate clean fuzz fuzz-kernel fuzz-quick \
        fuzz-api soak
.DELETE_ON_ERROR:

help:
	@echo "make run       build, install into .venv and start roughgas-server (API + workers)"
	@echo "make run-kernel  the kernel alone: the soda-lime glass case, T and R against tau"
	@echo "make test      build everything and run the kernel's and the Python tests"
	@echo "make check     the kernel's C tests under AddressSanitizer and UBSan"
	@echo "make fuzz      the fuzzers for FUZZ_SECONDS (600) each; make fuzz-kernel: the kernel's alone"
	@echo "make bench     benchmarks (kernel, theory, service), one JSON line per workload"
	@echo "make bench-n1e7  the kernel at N = 10^7 (minutes): collision rate, peak RSS"
	@echo "make bench-ab AB_LIBS=\"a.so b.so\"  builds of the kernel alternated in one thread: speed ratios despite the drift"
	@echo "make validate  slow physics validations (more seeds, the paper's N, later times)"
	@echo "make fuzz-api  the HTTP API's fuzz of make test, ten times the cases, for FUZZ_SECONDS"
	@echo "make soak      kill -9 of workers and server mid-sweep, then 20 clients for 60 s (minutes)"
	@echo "make reproduce the paper's figures end to end, with their DSMC companions: docs/REPRODUCTION.md (about 25 min on 2 shared cores)"
	@echo "make reproduce-quick  the same, small and short, into docs/reproduction-quick/"
	@echo "make docker    build the container image (needs a Docker engine)"
	@echo "make clean     remove build products"

# --- set-up ---------------------------------------------------------------------------------
deps: $(GSL_HDR)
$(GSL_HDR):
	@if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "installing libgsl-dev"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libgsl-dev) >/dev/null; \
	else echo "GSL headers missing: install libgsl-dev (or gsl-devel) and run make again" >&2; exit 1; fi

# the dashboard's browser tests (tests/ui) drive Debian's chromium through its chromium-driver;
# installed when root, as GSL is.  Without them those tests are skipped and say why.
CHROMEDRIVER := /usr/bin/chromedriver
browser: $(CHROMEDRIVER)
$(CHROMEDRIVER):
	@if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "installing chromium chromium-driver (the dashboard's browser tests)"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver) >/dev/null \
	    || echo "chromium could not be installed: the browser tests of tests/ui will be skipped" >&2; \
	else echo "chromium-driver missing: install chromium and chromium-driver to run the browser tests of tests/ui" >&2; fi

# .venv/.deps: the third-party packages; .venv/.service and .venv/.client: the project's own
# packages, installed editable.  The binding embeds the kernel's static archive, so it is rebuilt
# whenever the kernel changes.
venv: $(VENV)/.service $(VENV)/.client

# Debian's own python3 needs python3-venv (ensurepip) and python3-dev (Python.h, for the cffi
# extension); they are installed when missing and we are root
PY_HEADERS_OK := $(PYTHON) -c "import sysconfig, os, ensurepip; raise SystemExit(not os.path.exists(os.path.join(sysconfig.get_paths()['include'], 'Python.h')))"

$(VENV)/.deps: requirements.txt
	@if ! $(PY_HEADERS_OK) 2>/dev/null; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing python3-venv python3-dev"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv python3-dev) >/dev/null; \
	  else echo "Python headers or venv missing: install python3-dev and python3-venv" >&2; exit 1; fi; \
	fi
	test -x $(VPY) || $(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install -q --upgrade pip
	$(VPY) -m pip install -q -r requirements.txt
	touch $@

$(VENV)/.service: $(VENV)/.deps $(BUILD)/libroughgas.a kernel/include/roughgas.h \
                  service/pyproject.toml service/setup.py service/roughgas_service/_build_kernel.py
	$(VPY) -m pip install -q --no-build-isolation --no-deps -e ./service
	touch $@

$(VENV)/.client: $(VENV)/.deps $(wildcard client/pyproject.toml)
	@if [ -f client/pyproject.toml ]; then $(VPY) -m pip install -q --no-build-isolation --no-deps -e ./client; fi
	touch $@

# --- the kernel ------------------------------------------------------------------------------
kernel: $(BUILD)/libroughgas.so $(BUILD)/libroughgas.a

$(BUILD)/obj/%.o: kernel/src/%.c $(KERNEL_HDR) | $(GSL_HDR)
	@mkdir -p $(@D)
	@echo "  CC      $<"
	@$(CC) $(CFLAGS_KERNEL) -c $< -o $@

$(BUILD)/libroughgas.so: $(KERNEL_OBJ)
	@echo "  LINK    $@"
	@$(CC) -shared -o $@ $^ $(LIBS)

$(BUILD)/libroughgas.a: $(KERNEL_OBJ)
	@echo "  AR      $@"
	@rm -f $@ && ar rcs $@ $^

$(BUILD)/tests/%: tests/kernel/%.c $(CTEST_HDR) $(BUILD)/libroughgas.a
	@mkdir -p $(@D)
	@echo "  CC      $@"
	@$(CC) $(CFLAGS_KERNEL) -Itests/kernel $< -o $@ $(BUILD)/libroughgas.a $(LIBS)

$(BUILD)/san/%.o: kernel/src/%.c $(KERNEL_HDR) | $(GSL_HDR)
	@mkdir -p $(@D)
	@echo "  CC san  $<"
	@$(CC) $(WARN) $(SAN) -fPIC -D_POSIX_C_SOURCE=200809L -Ikernel/include -Ikernel/src -c $< -o $@

$(BUILD)/san-tests/%: tests/kernel/%.c $(CTEST_HDR) $(SAN_OBJ)
	@mkdir -p $(@D)
	@echo "  CC san  $@"
	@$(CC) $(WARN) $(SAN) -D_POSIX_C_SOURCE=200809L -Ikernel/include -Ikernel/src -Itests/kernel \
	  $< -o $@ $(SAN_OBJ) $(LIBS)

$(BUILD)/rg-bench: kernel/bench/bench.c kernel/bench/workloads.h $(BUILD)/libroughgas.a
	@echo "  CC      $@"
	@$(CC) $(CFLAGS_KERNEL) $< -o $@ $(BUILD)/libroughgas.a $(LIBS)

$(BUILD)/rg-interleave: kernel/bench/interleave.c kernel/bench/workloads.h kernel/include/roughgas.h
	@echo "  CC      $@"
	@$(CC) $(CFLAGS_KERNEL) $< -o $@ -ldl

$(BUILD)/rg-run: kernel/bench/run.c $(BUILD)/libroughgas.a
	@echo "  CC      $@"
	@$(CC) $(CFLAGS_KERNEL) $< -o $@ $(BUILD)/libroughgas.a $(LIBS)

# --- use -------------------------------------------------------------------------------------
run: venv
	@mkdir -p data
	$(VENV)/bin/roughgas-server

# the kernel alone: the soda-lime glass case, T(tau) and R(tau) printed
run-kernel: $(BUILD)/rg-run
	$(BUILD)/rg-run

test: test-kernel test-scalar test-bench-ab fuzz-quick test-python

test-kernel: $(CTESTS)
	@bash tests/kernel/run-all.sh $(CTESTS)

# make bench-ab's driver on a small workload (the build against itself): it builds and runs
test-bench-ab: $(BUILD)/rg-interleave kernel
	@$(BUILD)/rg-interleave -n 500 -p 20 -e 10 -s 1 -c 500 $(BUILD)/libroughgas.so \
	  $(BUILD)/libroughgas.so > $(BUILD)/bench-ab.txt && cat $(BUILD)/bench-ab.txt && \
	  test "$$(grep -c 'speed vs first' $(BUILD)/bench-ab.txt)" = 2

# the scan's scalar path (the sanitizer build has no AVX2) against the same trajectory fixture
# as the vector path of test-kernel: the two agree bit for bit (kernel/src/scan.h)
test-scalar: $(BUILD)/san-tests/test_trajectory
	@$(SAN_ENV) $<

test-python: venv browser
	$(VPY) -m pytest tests -q -m "not slow"

check: $(SANTESTS)
	@$(SAN_ENV) RG_TEST_QUICK=1 bash tests/kernel/run-all.sh $(SANTESTS)

# --- fuzzing --------------------------------------------------------------------------------
SAN_ENV := ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1

# the kernel fuzz (tests/kernel/fuzz.h), bounded and deterministic (400 cases, a few seconds),
# under ASan and UBSan with a time limit: part of make test
fuzz-quick: $(BUILD)/san-tests/test_fuzz
	@$(SAN_ENV) timeout 300 $<

# make fuzz runs every fuzzer for FUZZ_SECONDS; other fuzzers add themselves as prerequisites
FUZZ_SECONDS ?= 600
fuzz: fuzz-kernel

# the HTTP API's fuzz of make test (schemathesis against live servers) with ten times the cases
# per operation, each of its three clients' runs filled up to FUZZ_SECONDS / 3 by repeated
# fuzzing; prints schemathesis' summaries
fuzz: fuzz-api
fuzz-api: venv
	ROUGHGAS_FUZZ_EXAMPLES=100 ROUGHGAS_FUZZ_MAX_S=$$(( $(FUZZ_SECONDS) / 3 )) \
	  $(VPY) -m pytest tests/service/test_fuzz_api.py -q -s -p no:cacheprovider

# The kernel fuzz for FUZZ_SECONDS: libFuzzer (clang -fsanitize=fuzzer, with ASan and UBSan,
# corpus in build/fuzz/corpus) when clang can build it (clang and libclang-rt-dev are installed
# through apt-get when missing and we are root), otherwise test_fuzz's random run under the
# sanitizers for as long.  A crash leaves its input in build/fuzz/ (crash-*).
FUZZ_CC      := clang
FUZZ_FLAGS   := $(WARN) -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined \
                -fno-sanitize-recover=all -D_POSIX_C_SOURCE=200809L -Ikernel/include -Ikernel/src
FUZZ_OBJ     := $(patsubst kernel/src/%.c,$(BUILD)/fuzz/obj/%.o,$(KERNEL_SRC))
FUZZ_PROBE   := echo 'int LLVMFuzzerTestOneInput(const char *d, long n) { return (int)(d[0] + n); }' \
                | $(FUZZ_CC) -fsanitize=fuzzer -x c - -o /dev/null 2>/dev/null

fuzz-kernel: $(BUILD)/san-tests/test_fuzz
	@if ! command -v $(FUZZ_CC) >/dev/null && [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "installing clang libclang-rt-dev (libFuzzer)"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq clang libclang-rt-dev) >/dev/null; \
	fi
	@if $(FUZZ_PROBE); then \
	  $(MAKE) --no-print-directory $(BUILD)/fuzz/fuzz_kernel && mkdir -p $(BUILD)/fuzz/corpus && \
	  echo "fuzz-kernel: libFuzzer for $(FUZZ_SECONDS) s" && cd $(BUILD)/fuzz && $(SAN_ENV) \
	    ./fuzz_kernel -max_total_time=$(FUZZ_SECONDS) -timeout=10 -rss_limit_mb=2048 \
	      -print_final_stats=1 corpus; \
	else \
	  echo "fuzz-kernel: no libFuzzer ($(FUZZ_CC) -fsanitize=fuzzer), a random run of $(FUZZ_SECONDS) s"; \
	  $(SAN_ENV) RG_FUZZ_CASES=1e15 RG_FUZZ_SECONDS=$(FUZZ_SECONDS) RG_FUZZ_SEED=$$(date +%s) \
	    $(BUILD)/san-tests/test_fuzz; \
	fi

$(BUILD)/fuzz/obj/%.o: kernel/src/%.c $(KERNEL_HDR) | $(GSL_HDR)
	@mkdir -p $(@D)
	@echo "  CC fuzz $<"
	@$(FUZZ_CC) $(FUZZ_FLAGS) -fsanitize=fuzzer-no-link -c $< -o $@

$(BUILD)/fuzz/fuzz_kernel: tests/kernel/fuzz_kernel.c $(CTEST_HDR) $(FUZZ_OBJ)
	@echo "  CC fuzz $@"
	@$(FUZZ_CC) $(FUZZ_FLAGS) -fsanitize=fuzzer -Itests/kernel $< -o $@ $(FUZZ_OBJ) $(LIBS)

bench: $(BUILD)/rg-bench venv
	$(BUILD)/rg-bench
	$(VPY) service/bench/bench_theory.py
	$(VPY) service/bench/bench_service.py
	$(VPY) service/bench/bench_dask.py
	$(VPY) client/bench/bench_cli.py

# N = 10^7 in at most 2 GB: minutes of setup and run, so only on demand (collision rate, peak RSS)
bench-n1e7: $(BUILD)/rg-bench
	$(BUILD)/rg-bench n1e7

# two or more builds of the kernel alternated in short slices in one thread, the first the
# reference: make bench-ab AB_LIBS="other/build/libroughgas.so build/libroughgas.so"
# [AB_ARGS="-w sb1e5"] (a workload of rg-bench, smooth2916 by default; kernel/bench/interleave.c)
bench-ab: $(BUILD)/rg-interleave kernel
	@test -n "$(AB_LIBS)" || { echo 'bench-ab: set AB_LIBS="a/libroughgas.so b/libroughgas.so"'; exit 2; }
	$(BUILD)/rg-interleave $(AB_ARGS) $(AB_LIBS)

validate: $(CTESTS) venv
	RG_VALIDATE=1 bash tests/kernel/run-all.sh $(CTESTS)
	$(VPY) -m pytest tests -q -m slow

# crash safety and load of a real server (loopback only, bounded): README "Reliability"
soak: venv
	$(VPY) tests/soak/soak.py

# the paper end to end through the service (a server on data/reproduction.db, every figure's
# sweeps, docs/REPRODUCTION.md and docs/reproduction/*.png); a rerun reuses the stored jobs
reproduce: venv
	$(VPY) -m reproduce.run

# the same with small N and short runs, into docs/reproduction-quick/ (make test runs it too,
# through tests/reproduce)
reproduce-quick: venv
	$(VPY) -m reproduce.run --quick

# the container image; there is no container engine on the development machines or in CI
docker:
	docker build -f docker/Dockerfile -t roughgas:latest .

clean:
	rm -rf $(BUILD)
