# tests/runtime: host tests of the CAN protocol, the transports, the firmware
# simulator and the executor runtime over the user-space loopback transport.
# `make test-runtime` (part of `make test`).

RT_TEST_OBJ := $(OBJ)/runtime_tests

$(RT_TEST_OBJ)/proto_tool: tests/runtime/proto_tool.c executor/core/protocol.c executor/core/protocol.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) -o $@ tests/runtime/proto_tool.c executor/core/protocol.c

.PHONY: test-runtime
test-runtime: $(RT_TEST_OBJ)/proto_tool $(RT_TEST_DEPS)
	$(PY) -m pytest -q tests/runtime

TEST_TARGETS += test-runtime
