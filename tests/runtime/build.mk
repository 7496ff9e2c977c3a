# tests/runtime: host tests of the CAN protocol, the transports, the firmware
# simulator and the executor runtime over the user-space loopback transport.
# `make test-runtime` (part of `make test`).

RT_TEST_OBJ := $(OBJ)/runtime_tests

$(RT_TEST_OBJ)/proto_tool: tests/runtime/proto_tool.c executor/core/protocol.c executor/core/protocol.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) -o $@ tests/runtime/proto_tool.c executor/core/protocol.c

# Table maker on the project's writer (executor/host); only when that library's rules exist.
ifneq ($(VSAHOST_LIB),)
$(RT_TEST_OBJ)/mktable: tests/runtime/mktable.c $(VSAHOST_LIB) $(VSACORE_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -Iexecutor/host -Iexecutor/core -o $@ $< $(VSAHOST_LIB) $(VSACORE_LIB) -lm
RT_TEST_DEPS += $(RT_TEST_OBJ)/mktable
endif
$(RT_TEST_OBJ)/rtctl: tests/runtime/rtctl.c $(BUILD)/lib/libvsalcm.a
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(LCM_CFLAGS) -I$(BUILD)/lcmgen/c -o $@ $< $(BUILD)/lib/libvsalcm.a $(LCM_LIBS)
RT_TEST_DEPS += $(RT_TEST_OBJ)/rtctl $(BIN)/vsafw $(BIN)/vsacan $(VSAEXEC)

.PHONY: test-runtime
test-runtime: $(RT_TEST_OBJ)/proto_tool $(RT_TEST_DEPS)
	$(PY) -m pytest -q tests/runtime

TEST_TARGETS += test-runtime

# Loop timing against cyclictest, side by side (BENCH_S seconds, default 30).
.PHONY: bench-runtime
bench-runtime: $(RT_TEST_DEPS)
	$(PY) tests/runtime/bench_loop.py
BENCH_TARGETS += bench-runtime
