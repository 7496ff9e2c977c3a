# executor/canopen: the portable CANopen library (CiA 301 communication, CiA 402
# drive state machine): frame codecs, SDO client/server, object dictionary and
# EDS reader, PDO codec, device and master sides. build/lib/libvsacanopen.a,
# linked by vsaexec (master) and vsafw (device).

CANOPEN_DIR  := executor/canopen
CANOPEN_SRC  := $(sort $(wildcard $(CANOPEN_DIR)/co_*.c))
CANOPEN_HDRS := $(sort $(wildcard $(CANOPEN_DIR)/co_*.h)) executor/core/vsa_units.h
CANOPEN_INC  := -I$(CANOPEN_DIR)
CANOPEN_OBJ  := $(patsubst $(CANOPEN_DIR)/%.c,$(OBJ)/canopen/%.o,$(CANOPEN_SRC))
CANOPEN_LIB  := $(BUILD)/lib/libvsacanopen.a

$(OBJ)/canopen/%.o: $(CANOPEN_DIR)/%.c $(CANOPEN_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -Wshadow -c $< -o $@

$(CANOPEN_LIB): $(CANOPEN_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(AR) rcs $@ $^

ALL_TARGETS += $(CANOPEN_LIB)
