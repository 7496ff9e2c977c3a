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
endif
