# tests/canopen: the CANopen checks against python-canopen (an independent
# stack, PyPI `canopen`): vsafw as a CiA 402 drive driven by the library's
# master and BaseNode402; vsaexec's frames judged by the library, and the
# library's LocalNode as a drive vsaexec configures; the master (co_master)
# against the simulated drives in GoogleTest. On the host over the user-space
# loopback bus; VSA_CAN_BUS=vcan0 runs the same checks on SocketCAN (tests/hil's VM).

.PHONY: test-canopen
test-canopen: $(BIN)/vsafw $(BIN)/vsacan $(VSAEXEC) $(OBJ)/runtime_tests/mktable canopen-master-test
	$(PY) -m pytest -q tests/canopen

# GoogleTest of the master (co_master) against the simulated drives (drive.c)
# over an in-memory bus, plain and under ASan+UBSan: `make canopen-master-test`.
CO_MASTER_TEST   := $(BIN)/co_master_tests
CO_MASTER_ATEST  := $(ASAN)/bin/co_master_tests
CO_MASTER_TEST_C := $(CANOPEN_SRC) firmware_sim/drive.c firmware_sim/actuator.c
CO_MASTER_AOBJ   := $(patsubst %.c,$(ASAN)/obj/comaster/%.o,$(CO_MASTER_TEST_C))

$(ASAN)/obj/comaster/%.o: %.c $(CANOPEN_HDRS) $(FW_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) -c $< -o $@

$(CO_MASTER_TEST): tests/canopen/co_master_test.cc $(CANOPEN_LIB) $(OBJ)/fw/drive.o $(OBJ)/fw/actuator.o
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -o $@ $< $(OBJ)/fw/drive.o $(OBJ)/fw/actuator.o $(CANOPEN_LIB) $(GTEST_LIBS)

$(CO_MASTER_ATEST): tests/canopen/co_master_test.cc $(CO_MASTER_AOBJ)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(SANFLAGS) -o $@ $< $(CO_MASTER_AOBJ) $(GTEST_LIBS)

.PHONY: canopen-master-test
canopen-master-test: $(CO_MASTER_TEST) $(CO_MASTER_ATEST)
	$(CO_MASTER_TEST)
	$(SAN_RUN) $(CO_MASTER_ATEST)

ALL_TARGETS += $(CO_MASTER_TEST)

TEST_TARGETS += test-canopen

# libFuzzer target for the CANopen decoders and state machines (ASan+UBSan): a
# short run in `make test` (CANOPEN_FUZZ_SMOKE_SECONDS, default 20), a long one
# in `make fuzz` (FUZZ_SECONDS, default 600).
CANOPEN_FUZZ := $(BUILD)/fuzz/canopen/fuzz_canopen
CANOPEN_FUZZ_SMOKE_SECONDS ?= 20
$(CANOPEN_FUZZ): tests/canopen/fuzz_canopen.c $(CANOPEN_SRC) $(CANOPEN_HDRS) executor/can/frame_conv.h
	@mkdir -p $(dir $@)
	clang -std=c11 -g -O1 -Wall -Wextra -Werror -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
	  -o $@ tests/canopen/fuzz_canopen.c $(CANOPEN_SRC)
.PHONY: fuzz-canopen-smoke fuzz-canopen
fuzz-canopen-smoke: $(CANOPEN_FUZZ)
	$(call run-libfuzzer,$(CANOPEN_FUZZ),$(BUILD)/fuzz/canopen,CANopen decoders,$(CANOPEN_FUZZ_SMOKE_SECONDS),1024)
fuzz-canopen: $(CANOPEN_FUZZ)
	$(call run-libfuzzer,$(CANOPEN_FUZZ),$(BUILD)/fuzz/canopen,CANopen decoders,$(or $(FUZZ_SECONDS),600),1024)
TEST_TARGETS += fuzz-canopen-smoke
FUZZ_TARGETS += fuzz-canopen

CANOPEN_BUSLOAD_TOOL := $(OBJ)/canopen_tests/busload_tool
$(CANOPEN_BUSLOAD_TOOL): tests/canopen/busload_tool.c executor/canopen/co_busload.c executor/canopen/co_busload.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) -o $@ tests/canopen/busload_tool.c executor/canopen/co_busload.c
test-canopen: $(CANOPEN_BUSLOAD_TOOL)
