# executor/test: GoogleTest unit tests of the table format, writer, core and
# state machine (C tested from C++), built twice: plain and under ASan/UBSan.
# `make executor-test` runs both (part of `make test`).

EXTEST_SRC  := $(sort $(wildcard executor/test/*.cc))
EXTEST_HDR  := $(wildcard executor/test/*.h executor/test/data/*) $(VSAHOST_HDR)
EXTEST_BIN  := $(BIN)/executor_tests
EXTEST_ABIN := $(ASAN)/bin/executor_tests
EXTEST_INC  := -Iexecutor/test -Iexecutor/host -Iexecutor/core -DVSA_TEST_DATA='"$(abspath executor/test/data)"'

$(EXTEST_BIN): $(EXTEST_SRC) $(EXTEST_HDR) $(VSAHOST_LIB) $(VSACORE_LIB)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(EXTEST_INC) -o $@ $(EXTEST_SRC) $(VSAHOST_LIB) $(VSACORE_LIB) $(GTEST_LIBS) -lm

$(EXTEST_ABIN): $(EXTEST_SRC) $(EXTEST_HDR) $(VSAHOST_ALIB) $(VSACORE_ALIB)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(SANFLAGS) -DVSA_TEST_SANITIZED=1 $(EXTEST_INC) -o $@ $(EXTEST_SRC) $(VSAHOST_ALIB) $(VSACORE_ALIB) $(GTEST_LIBS) -lm

.PHONY: executor-test executor-test-plain executor-test-asan
executor-test-plain: $(EXTEST_BIN)
	$(EXTEST_BIN)
executor-test-asan: $(EXTEST_ABIN)
	$(SAN_RUN) $(EXTEST_ABIN)
executor-test: executor-test-plain executor-test-asan

ALL_TARGETS  += $(EXTEST_BIN)
TEST_TARGETS += executor-test
