# executor/can: the CAN transports (SocketCAN and the user-space loopback) behind
# one small interface (can_transport.h), and the conversion between the portable
# frame type and Linux `struct can_frame`. Used by vsaexec, vsafw and vsacan:
# build/lib/libvsacan.a.

CAN_DIR     := executor/can
CAN_SRC     := $(CAN_DIR)/can_transport.c $(CAN_DIR)/can_socketcan.c $(CAN_DIR)/can_loop.c
CAN_HDRS    := executor/canopen/co_frame.h executor/canopen/co_config.h $(CAN_DIR)/can_transport.h $(CAN_DIR)/frame_conv.h
CAN_INC     := -I$(CAN_DIR)
CAN_OBJ_DIR := $(OBJ)/can
CAN_OBJ     := $(patsubst %.c,$(CAN_OBJ_DIR)/%.o,$(notdir $(CAN_SRC)))
CAN_LIB     := $(BUILD)/lib/libvsacan.a

$(CAN_OBJ_DIR)/%.o: $(CAN_DIR)/%.c $(CAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c $< -o $@

$(CAN_LIB): $(CAN_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(AR) rcs $@ $^

ALL_TARGETS += $(CAN_LIB)
