# planner/: libvsaplan (the library, C++17) and the thin CLI vsaplan.
PLANNER_SRC  := $(wildcard planner/src/*.cpp)
PLANNER_OBJ  := $(patsubst planner/src/%.cpp,$(OBJ)/planner/%.o,$(PLANNER_SRC))
PLANNER_LIB  := $(BUILD)/lib/libvsaplan.a
PLANNER_INC  := -Iplanner/include -Iexecutor/host -Iexecutor/core $(EIGEN_CFLAGS)
PLANNER_LIBS := $(VSA_HOST_LIBS) -lnlopt -lm
PLANNER_TEST_SRC := $(wildcard planner/test/*_test.cpp)
PLANNER_TEST_BIN := $(BUILD)/test/planner_tests

ALL_TARGETS  += $(BIN)/vsaplan
TEST_TARGETS += planner-test

$(OBJ)/planner/%.o: planner/src/%.cpp $(wildcard planner/include/vsaplan/*.hpp)
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) $(PLANNER_INC) -c $< -o $@

# The certificate's DP and window loops take about 7 % less CPU at -O3 (make bench);
# -O3 keeps IEEE semantics (no fast-math, no contraction in ISO C++), so its
# numbers are the same bit for bit (checked on both reference tasks).
$(OBJ)/planner/certificate.o: CXXFLAGS += -O3

$(PLANNER_LIB): $(PLANNER_OBJ)
	@mkdir -p $(@D)
	ar rcs $@ $^

$(BIN)/vsaplan: planner/cli/vsaplan.cpp $(PLANNER_LIB) $(VSAHOST_LIB) $(VSACORE_LIB)
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) $(PLANNER_INC) $< $(PLANNER_LIB) $(PLANNER_LIBS) -o $@

$(PLANNER_TEST_BIN): $(PLANNER_TEST_SRC) $(wildcard planner/test/*.hpp) $(PLANNER_LIB) $(VSAHOST_LIB) $(VSACORE_LIB)
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) $(PLANNER_INC) -Iplanner/test $(PLANNER_TEST_SRC) $(PLANNER_LIB) $(PLANNER_LIBS) $(GTEST_LIBS) -o $@

.PHONY: planner-test
planner-test: $(PLANNER_TEST_BIN)
	$(PLANNER_TEST_BIN)

# The plot scripts, next to the binaries so vsaplan finds them from anywhere.
PLANNER_PLOTS := $(patsubst planner/plot/%,$(BUILD)/share/vsaplan/%,$(wildcard planner/plot/*.py))
ALL_TARGETS   += $(PLANNER_PLOTS)
$(BUILD)/share/vsaplan/%.py: planner/plot/%.py
	@mkdir -p $(@D)
	cp $< $@

# make bench: the planner's phases and the DP certificate as the competing approach.
$(BUILD)/bench/plan_bench: planner/bench/plan_bench.cpp $(PLANNER_LIB) $(VSAHOST_LIB) $(VSACORE_LIB)
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) $(PLANNER_INC) $< $(PLANNER_LIB) $(PLANNER_LIBS) -o $@

.PHONY: bench-planner bench-planner-family
bench-planner: $(BUILD)/bench/plan_bench
	$(BUILD)/bench/plan_bench

# The whole generalisation family (tests/planner/test_family.py; make test runs its first tasks).
bench-planner-family: $(BIN)/vsaplan $(BIN)/vsatable $(PLANNER_PLOTS)
	FAMILY=all $(PY) -m pytest -q -s -p no:cacheprovider tests/planner/test_family.py

BENCH_TARGETS += bench-planner bench-planner-family

# make tsan: the planner built with ThreadSanitizer (its roadmap sweep, tracker,
# class search and certificate run on all cores) planning both reference tasks,
# certificate included; fails on any report. About 4 minutes on 2 cores, so not
# in make test.
PLANNER_TSAN := $(BUILD)/tsan
.PHONY: planner-tsan
planner-tsan:
	@$(MAKE) --no-print-directory BUILD=$(PLANNER_TSAN) CXXFLAGS="$(CXXFLAGS) -O1 -fsanitize=thread" \
	  CFLAGS="$(CFLAGS) -O1 -fsanitize=thread" $(PLANNER_TSAN)/bin/vsaplan
	@for t in planner/tasks/crank_gamma2.json planner/tasks/crank_gamma10.json; do \
	  echo "tsan: vsaplan plan --task $$t"; \
	  TSAN_OPTIONS="halt_on_error=1 exitcode=66" $(PLANNER_TSAN)/bin/vsaplan plan --task $$t \
	    --out $(PLANNER_TSAN)/out/$$(basename $$t .json) --no-plot --quiet > $(PLANNER_TSAN)/last.log 2>&1 \
	    || { cat $(PLANNER_TSAN)/last.log; echo "tsan: FAILED on $$t"; exit 1; }; \
	  grep -E '^(search|optimum):' $(PLANNER_TSAN)/last.log; \
	done; echo "tsan: no data race reported"

TSAN_TARGETS += planner-tsan
