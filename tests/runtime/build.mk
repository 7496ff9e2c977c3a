# tests/runtime: host tests of the CANopen frames the executor sends and reads,
# the transports, the firmware simulator and the executor runtime over the
# user-space loopback transport. `make test-runtime` (part of `make test`).

RT_TEST_OBJ := $(OBJ)/runtime_tests

# The master's encoders and decoders on the command line (ASan+UBSan), for
# test_protocol_dbc.py.
$(RT_TEST_OBJ)/co_tool: tests/runtime/co_tool.c $(CANOPEN_SRC) $(CANOPEN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) -o $@ tests/runtime/co_tool.c $(CANOPEN_SRC)

# The transports' own echo on the command line, for test_transport.py.
$(RT_TEST_OBJ)/echo_tool: tests/runtime/echo_tool.c $(CAN_SRC) $(CAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) -o $@ tests/runtime/echo_tool.c $(CAN_SRC)

# Table maker on the project's writer (executor/host); only when that library's rules exist.
ifneq ($(VSAHOST_LIB),)
$(RT_TEST_OBJ)/mktable: tests/runtime/mktable.c $(VSAHOST_LIB) $(VSACORE_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -Iexecutor/host -Iexecutor/core -o $@ $< $(VSAHOST_LIB) $(VSACORE_LIB) -lm
RT_TEST_DEPS += $(RT_TEST_OBJ)/mktable
endif
# The loop bench's witness of a CPU (bench_loop.py): samples' due and wake-up times.
$(RT_TEST_OBJ)/wake_probe: tests/runtime/wake_probe.c
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -o $@ $<
$(RT_TEST_OBJ)/rtctl: tests/runtime/rtctl.c $(BUILD)/lib/libvsalcm.a
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(LCM_CFLAGS) -I$(BUILD)/lcmgen/c -o $@ $< $(BUILD)/lib/libvsalcm.a $(LCM_LIBS)
$(RT_TEST_OBJ)/alloc_count.so: tests/runtime/alloc_count.c
	@mkdir -p $(dir $@)
	$(CC) -std=c11 -O2 -g -Wall -Wextra -Werror -fPIC -shared -o $@ $< -ldl
RT_TEST_DEPS += $(RT_TEST_OBJ)/wake_probe $(RT_TEST_OBJ)/rtctl $(RT_TEST_OBJ)/alloc_count.so $(BIN)/vsafw $(BIN)/vsacan $(VSAEXEC)

# Sanitizer builds of the runtime for the tests: ASan+UBSan (build/asan/bin) and
# ThreadSanitizer (build/tsan/bin), from the same sources (core included).
RT_SAN_C     := $(RT_EXEC_SRC) $(CAN_SRC) $(CANOPEN_SRC) $(sort $(wildcard executor/core/*.c))
RT_SAN_FW    := firmware_sim/vsafw.c firmware_sim/drive.c firmware_sim/actuator.c $(CAN_SRC) $(CANOPEN_SRC) $(CLI_DIR)/cli_args.c
RT_TSANFLAGS := -fsanitize=thread -fno-omit-frame-pointer -O1 -g
RT_LCMGEN_C  := $(patsubst lcmtypes/%.lcm,$(BUILD)/lcmgen/c/vsa_%.c,$(sort $(wildcard lcmtypes/*.lcm)))
RT_SAN_HDRS  := $(RT_EXEC_HDRS) $(wildcard executor/core/*.h) $(FW_HDRS)

# one compiler call per binary; generated LCM code is not -Wextra clean, so it is
# compiled without -Werror in the same call via a separate object step
$(BUILD)/%/obj/rt_lcmgen.o: $(RT_LCMGEN_STAMP)
	@mkdir -p $(dir $@)
	$(CC) -std=c11 -g -w $(if $(filter tsan,$*),$(RT_TSANFLAGS),$(SANFLAGS)) $(LCM_CFLAGS) -I$(RT_LCMGEN_DIR) \
	  -r -nostdlib -o $@ $(RT_LCMGEN_C)

$(ASAN)/bin/vsaexec: $(RT_SAN_C) $(RT_SAN_HDRS) $(ASAN)/obj/rt_lcmgen.o
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) -pthread $(CAN_INC) $(CLI_INC) $(LCM_CFLAGS) -I$(RT_LCMGEN_DIR) -Iexecutor/core -o $@ $(RT_SAN_C) \
	  $(ASAN)/obj/rt_lcmgen.o $(LCM_LIBS) -lm
$(BUILD)/tsan/bin/vsaexec: $(RT_SAN_C) $(RT_SAN_HDRS) $(BUILD)/tsan/obj/rt_lcmgen.o
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(RT_TSANFLAGS) -pthread $(CAN_INC) $(CLI_INC) $(LCM_CFLAGS) -I$(RT_LCMGEN_DIR) -Iexecutor/core -o $@ $(RT_SAN_C) \
	  $(BUILD)/tsan/obj/rt_lcmgen.o $(LCM_LIBS) -lm
$(ASAN)/bin/vsafw: $(RT_SAN_FW) $(RT_SAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) -pthread $(CAN_INC) $(CLI_INC) -o $@ $(RT_SAN_FW)
$(ASAN)/bin/vsacan: executor/linux/vsacan.c $(CAN_SRC) $(RT_SAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) $(CAN_INC) -o $@ executor/linux/vsacan.c $(CAN_SRC)
ifneq ($(VSACORE_LIB),)
RT_TEST_DEPS += $(ASAN)/bin/vsaexec $(ASAN)/bin/vsafw $(ASAN)/bin/vsacan $(BUILD)/tsan/bin/vsaexec
endif

.PHONY: test-runtime
test-runtime: $(RT_TEST_OBJ)/co_tool $(RT_TEST_OBJ)/echo_tool $(RT_TEST_DEPS)
	$(PY) -m pytest -q tests/runtime

TEST_TARGETS += test-runtime

# Loop timing against cyclictest, side by side (BENCH_ROUNDS x BENCH_S seconds, default 4 x 10).
.PHONY: bench-runtime
bench-runtime: $(RT_TEST_DEPS)
	$(PY) tests/runtime/bench_loop.py
BENCH_TARGETS += bench-runtime

# The CANopen decoders are fuzzed by tests/canopen/fuzz_canopen.c (fuzz-canopen-smoke, fuzz-canopen).
