# tests/canopen: the CANopen checks against python-canopen (an independent
# stack, PyPI `canopen`): vsafw as a CiA 402 drive driven by the library's
# master and BaseNode402. On the host over the user-space loopback bus;
# VSA_CAN_BUS=vcan0 runs the same checks on SocketCAN (tests/hil's VM).

.PHONY: test-canopen
test-canopen: $(BIN)/vsafw
	$(PY) -m pytest -q tests/canopen

TEST_TARGETS += test-canopen

# libFuzzer target for the CANopen decoders and state machines (ASan+UBSan): a
# short run in `make test` (CANOPEN_FUZZ_SMOKE_SECONDS, default 20), a long one
# in `make fuzz` (FUZZ_SECONDS, default 600).
CANOPEN_FUZZ := $(BUILD)/fuzz/canopen/fuzz_canopen
CANOPEN_FUZZ_SMOKE_SECONDS ?= 20
$(CANOPEN_FUZZ): tests/canopen/fuzz_canopen.c $(CANOPEN_SRC) $(CANOPEN_HDRS) executor/can/frame_conv.h
	@mkdir -p $(dir $@)
	clang -std=c11 -g -O1 -Wall -Wextra -Werror -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
	  -o $@ tests/canopen/fuzz_canopen.c $(CANOPEN_SRC) executor/core/protocol.c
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
