# executor/linux: the Linux runtime vsaexec, the CAN transports, and vsacan.
# The protocol encoder (executor/core/protocol.c) is compiled here into our own
# objects as well; the core library builds its own copy.

RT_OBJ      := $(OBJ)/rt
RT_CAN_SRC  := executor/core/protocol.c executor/linux/can_transport.c \
               executor/linux/can_socketcan.c executor/linux/can_loop.c
RT_CAN_HDRS := executor/core/protocol.h executor/linux/can_transport.h executor/linux/frame_conv.h
RT_CAN_OBJ  := $(patsubst %.c,$(RT_OBJ)/%.o,$(notdir $(RT_CAN_SRC)))
RT_CAN_LIB  := $(BUILD)/lib/libvsacan.a
VSACAN      := $(BIN)/vsacan

$(RT_OBJ)/protocol.o: executor/core/protocol.c executor/core/protocol.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c $< -o $@

$(RT_OBJ)/%.o: executor/linux/%.c $(RT_CAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c $< -o $@

$(RT_CAN_LIB): $(RT_CAN_OBJ)
	@mkdir -p $(dir $@)
	$(AR) rcs $@ $^

$(VSACAN): $(RT_OBJ)/vsacan.o $(RT_CAN_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -static -o $@ $^

ALL_TARGETS += $(VSACAN)

# ---- vsaexec: needs the executor core library (executor/core/build.mk) and the LCM types.
VSAEXEC      := $(BIN)/vsaexec
RT_LCMGEN_DIR   := $(BUILD)/lcmgen/c
RT_LCMGEN_STAMP := $(BUILD)/lcmgen/.c.stamp
RT_LCMTYPES_LIB := $(BUILD)/lib/libvsalcm.a
RT_EXEC_SRC  := executor/linux/vsaexec.c executor/linux/lcm_bridge.c executor/linux/control_msg.c \
                executor/linux/table_store.c
RT_EXEC_HDRS := $(RT_CAN_HDRS) executor/linux/runtime.h executor/linux/rt_mailbox.h executor/linux/lcm_bridge.h \
                executor/linux/control_msg.h \
                $(wildcard executor/core/vsa_*.h)
RT_EXEC_OBJ  := $(patsubst executor/linux/%.c,$(RT_OBJ)/exec/%.o,$(RT_EXEC_SRC))

ifneq ($(VSACORE_LIB),)
$(RT_OBJ)/exec/%.o: executor/linux/%.c $(RT_EXEC_HDRS) $(RT_LCMGEN_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -pthread $(LCM_CFLAGS) -I$(RT_LCMGEN_DIR) -c $< -o $@

$(VSAEXEC): $(RT_EXEC_OBJ) $(RT_CAN_LIB) $(VSACORE_LIB) $(RT_LCMTYPES_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -pthread -rdynamic -o $@ $(RT_EXEC_OBJ) $(RT_CAN_LIB) $(VSACORE_LIB) $(RT_LCMTYPES_LIB) $(LCM_LIBS)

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
	ASAN_OPTIONS=detect_leaks=1:abort_on_error=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 $(CMSG_ATEST)

ALL_TARGETS  += $(CMSG_TEST)
TEST_TARGETS += control-msg-test
endif
