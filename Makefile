# vsa-compliance: planner, lookup table, executor, firmware simulator, tests.
#
# The two commands a user types are `make demo` and `make test`; both install
# what is missing first (`make deps`, idempotent). Everything builds out of tree
# into build/, executables into build/bin/.
#
# Each directory contributes a fragment `<dir>/build.mk` (and `<dir>/<sub>/build.mk`)
# that appends to the aggregate lists below; this file only holds the shared
# conventions, so adding a module never means editing someone else's rules.

SHELL       := /bin/bash
.DEFAULT_GOAL := all
BUILD       := build
BIN         := $(BUILD)/bin
OBJ         := $(BUILD)/obj
ASAN        := $(BUILD)/asan
VENV        := $(BUILD)/venv
PY          := $(VENV)/bin/python
NPROC       := $(shell nproc 2>/dev/null || echo 2)

CC          ?= gcc
CXX         ?= g++
WARN        := -Wall -Wextra -Werror
CFLAGS      := -std=c11 -O2 -g $(WARN) -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE
CXXFLAGS    := -std=c++17 -O2 -g $(WARN) -pthread
SANFLAGS    := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -O1 -g
# How a sanitized test binary runs: leaks checked, the first finding fatal.
SAN_RUN     := ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
EIGEN_CFLAGS:= -isystem /usr/include/eigen3
LCM_CFLAGS   = $(shell pkg-config --cflags lcm 2>/dev/null)
LCM_LIBS     = $(shell pkg-config --libs lcm 2>/dev/null)
GTEST_LIBS  := -lgtest -lgtest_main -pthread

# run-libfuzzer BINARY,DIR,LABEL,SECONDS,MAX_LEN[,SEED_DIRS]: runs a libFuzzer
# target (ASan+UBSan) for SECONDS with its corpus and artifacts under DIR, prints
# the execution count, and fails (showing the finding) when it finds anything.
# One recipe for every fuzz target of the project.
define run-libfuzzer
	@mkdir -p $(2)/corpus $(2)/artifacts
	@echo "fuzz: $(3) for $(4) s (libFuzzer, ASan+UBSan)"
	@ASAN_OPTIONS=detect_leaks=1 $(1) -max_total_time=$(4) -max_len=$(5) -print_final_stats=1 \
	  -artifact_prefix=$(2)/artifacts/ $(2)/corpus $(6) > $(2)/last.log 2>&1; rc=$$?; \
	  runs=$$(sed -n 's/^stat::number_of_executed_units: *//p' $(2)/last.log); \
	  echo "fuzz: $(3): $${runs:-?} executions in $(4) s, exit $$rc (log $(2)/last.log)"; \
	  if [ $$rc -ne 0 ]; then grep -E 'ERROR|SUMMARY|artifact|deadly' $(2)/last.log | head -20; fi; exit $$rc
endef

# Aggregates filled in by the fragments.
ALL_TARGETS   :=
TEST_TARGETS  :=
BENCH_TARGETS :=
FUZZ_TARGETS  :=
HIL_TARGETS   :=
SOAK_TARGETS  :=
TSAN_TARGETS  :=
DEMO_TARGETS  :=

include $(sort $(wildcard */build.mk */*/build.mk))

.PHONY: all deps test bench fuzz hil soak demo clean help
all: $(ALL_TARGETS)

## deps: install missing Debian packages (apt-get, sudo when not root) and the Python test venv
deps:
	@tests/tools/deps.sh

test: deps
	@$(MAKE) --no-print-directory -j$(NPROC) all
	@$(MAKE) --no-print-directory -k $(TEST_TARGETS) ; rc=$$?; \
	  if [ $$rc -eq 0 ]; then echo "make test: all suites passed"; else echo "make test: FAILED"; fi; exit $$rc

bench: deps
	@$(MAKE) --no-print-directory -j$(NPROC) all
	@$(MAKE) --no-print-directory $(BENCH_TARGETS)

fuzz: deps
	@$(MAKE) --no-print-directory $(FUZZ_TARGETS)

hil: deps
	@$(MAKE) --no-print-directory -j$(NPROC) all
	@$(MAKE) --no-print-directory $(HIL_TARGETS)

soak: deps
	@$(MAKE) --no-print-directory -j$(NPROC) all
	@$(MAKE) --no-print-directory $(SOAK_TARGETS)

tsan: deps
	@$(MAKE) --no-print-directory $(TSAN_TARGETS)

demo: deps
	@$(MAKE) --no-print-directory -j$(NPROC) all
	@$(MAKE) --no-print-directory $(DEMO_TARGETS)

# The loaded-host check: the same verdict beside two CPU hogs (tests/tools/loaded.sh).
.PHONY: test-loaded hil-loaded
test-loaded: deps
	@tests/tools/loaded.sh $(MAKE) --no-print-directory test
hil-loaded: deps
	@tests/tools/loaded.sh $(MAKE) --no-print-directory hil

clean:
	rm -rf $(BUILD)

help:
	@echo "make [all]   build everything into build/ (executables in build/bin/)"
	@echo "make deps    install missing Debian packages and the Python venv (idempotent)"
	@echo "make demo    plan the gamma=2 crank, write the table, run it on vcan against the firmware simulator"
	@echo "make test    the whole test suite (unit, sanitizers, fuzz smoke, vcan hardware-in-the-loop)"
	@echo "make bench   benchmarks, reported as ratios against a baseline run side by side"
	@echo "make hil     only the vcan hardware-in-the-loop tests"
	@echo "make test-loaded  make test beside two CPU hogs (the loaded-host check, tests/tools/loaded.sh)"
	@echo "make hil-loaded   make hil beside two CPU hogs"
	@echo "make fuzz    longer fuzzing runs"
	@echo "make tsan    the planner (all cores) under ThreadSanitizer on both reference tasks"
	@echo "make soak    long run of the executor against the firmware simulator"
	@echo "make m4      cross-compile the executor core for Cortex-M4F"
	@echo "make spy     start lcm-spy with the project's message types"
	@echo "make clean   remove build/"
