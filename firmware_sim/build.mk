# firmware_sim: build/bin/vsafw, the simulated joint drives (see firmware_sim/README.md).
# Portable device logic (drive.c, actuator.c) on the CANopen library
# (executor/canopen), a thin Linux shell (vsafw.c) on the CAN transports
# (executor/can). Links only libc, statically, so it runs in a bare VM.

VSAFW     := $(BIN)/vsafw
FW_SRC    := firmware_sim/vsafw.c firmware_sim/drive.c firmware_sim/actuator.c
FW_HDRS   := firmware_sim/drive.h firmware_sim/actuator.h
FW_OBJ    := $(patsubst firmware_sim/%.c,$(OBJ)/fw/%.o,$(FW_SRC))

$(OBJ)/fw/%.o: firmware_sim/%.c $(FW_HDRS) $(RT_CAN_HDRS) $(CANOPEN_HDRS) $(CLI_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -Wshadow $(CAN_INC) $(CLI_INC) -pthread -c $< -o $@

$(VSAFW): $(FW_OBJ) $(CANOPEN_LIB) $(RT_CAN_LIB) $(CLI_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -pthread -static -o $@ $(FW_OBJ) $(CANOPEN_LIB) $(RT_CAN_LIB) $(CLI_LIB)

ALL_TARGETS += $(VSAFW)
