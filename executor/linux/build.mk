# executor/linux: the Linux runtime vsaexec and vsacan (the CAN transports they
# use are in executor/can, executor/can/build.mk).

RT_OBJ      := $(OBJ)/rt
RT_CAN_HDRS := $(CAN_HDRS)
RT_CAN_LIB  := $(CAN_LIB)
VSACAN      := $(BIN)/vsacan

$(RT_OBJ)/%.o: executor/linux/%.c $(RT_CAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(CAN_INC) -c $< -o $@

$(VSACAN): $(RT_OBJ)/vsacan.o $(RT_CAN_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -static -o $@ $^

ALL_TARGETS += $(VSACAN)

# ---- vsaexec: needs the executor core library (executor/core/build.mk) and the LCM types.
VSAEXEC      := $(BIN)/vsaexec
RT_LCMGEN_DIR   := $(BUILD)/lcmgen/c
RT_LCMGEN_STAMP := $(BUILD)/lcmgen/.c.stamp
RT_LCMTYPES_LIB := $(BUILD)/lib/libvsalcm.a
RT_EXEC_SRC  := executor/linux/vsaexec.c executor/linux/options.c executor/linux/loop.c executor/linux/can_io.c \
                executor/linux/stats.c executor/linux/events.c executor/linux/rt_setup.c executor/linux/lcm_bridge.c \
                executor/linux/control_msg.c executor/linux/table_store.c $(CLI_DIR)/cli_args.c
RT_EXEC_HDRS := $(RT_CAN_HDRS) $(CLI_HDRS) $(CANOPEN_HDRS) $(wildcard executor/linux/*.h) \
                $(wildcard executor/core/vsa_*.h)
RT_EXEC_OBJ  := $(patsubst %.c,$(RT_OBJ)/exec/%.o,$(notdir $(RT_EXEC_SRC)))

ifneq ($(VSACORE_LIB),)
$(RT_OBJ)/exec/%.o: executor/linux/%.c $(RT_EXEC_HDRS) $(RT_LCMGEN_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -pthread $(CAN_INC) $(CLI_INC) $(LCM_CFLAGS) -I$(RT_LCMGEN_DIR) -c $< -o $@
$(RT_OBJ)/exec/cli_args.o: $(CLI_DIR)/cli_args.c $(CLI_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c $< -o $@

$(VSAEXEC): $(RT_EXEC_OBJ) $(RT_CAN_LIB) $(CANOPEN_LIB) $(VSACORE_LIB) $(RT_LCMTYPES_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -pthread -rdynamic -o $@ $(RT_EXEC_OBJ) $(RT_CAN_LIB) $(CANOPEN_LIB) $(VSACORE_LIB) \
	  $(RT_LCMTYPES_LIB) $(LCM_LIBS) -lm

ALL_TARGETS += $(VSAEXEC)

# ---- control_msg: GoogleTest unit test of the control message checks
# (executor/linux/test/control_msg_test.cc), plain and under ASan/UBSan with leak
# checking: `make control-msg-test` (part of `make test`). The ASan build reuses
# the sanitized LCM types object of tests/runtime/build.mk ($(ASAN)/obj/rt_lcmgen.o).
CMSG_TEST      := $(BIN)/control_msg_tests
CMSG_ATEST     := $(ASAN)/bin/control_msg_tests
CMSG_TEST_SRC  := executor/linux/test/control_msg_test.cc
CMSG_TEST_INC  := -Iexecutor/linux -isystem $(RT_LCMGEN_DIR)

$(ASAN)/obj/rt/control_msg.o: executor/linux/control_msg.c $(RT_EXEC_HDRS) $(RT_LCMGEN_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) $(LCM_CFLAGS) -I$(RT_LCMGEN_DIR) -c $< -o $@

$(CMSG_TEST): $(CMSG_TEST_SRC) $(RT_OBJ)/exec/control_msg.o $(RT_LCMTYPES_LIB)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(LCM_CFLAGS) $(CMSG_TEST_INC) -o $@ $(CMSG_TEST_SRC) $(RT_OBJ)/exec/control_msg.o \
	  $(RT_LCMTYPES_LIB) $(LCM_LIBS) $(GTEST_LIBS)

$(CMSG_ATEST): $(CMSG_TEST_SRC) $(ASAN)/obj/rt/control_msg.o $(ASAN)/obj/rt_lcmgen.o
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(SANFLAGS) $(LCM_CFLAGS) $(CMSG_TEST_INC) -o $@ $(CMSG_TEST_SRC) $(ASAN)/obj/rt/control_msg.o \
	  $(ASAN)/obj/rt_lcmgen.o $(LCM_LIBS) $(GTEST_LIBS)

.PHONY: control-msg-test
control-msg-test: $(CMSG_TEST) $(CMSG_ATEST)
	$(CMSG_TEST)
	$(SAN_RUN) $(CMSG_ATEST)

ALL_TARGETS  += $(CMSG_TEST)
TEST_TARGETS += control-msg-test
endif
