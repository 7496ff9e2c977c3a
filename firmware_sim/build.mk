# firmware_sim: build/bin/vsafw, simulated joint controllers (see firmware_sim/README.md).
# Links only libc (plus the CAN transports and protocol objects of executor/linux/build.mk).

VSAFW := $(BIN)/vsafw

$(OBJ)/fw/vsafw.o: firmware_sim/vsafw.c $(RT_CAN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(CAN_INC) -pthread -c $< -o $@

$(VSAFW): $(OBJ)/fw/vsafw.o $(RT_CAN_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -pthread -static -o $@ $^

ALL_TARGETS += $(VSAFW)
