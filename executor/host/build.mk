# executor/host: host-only library (may allocate): the table writer with adaptive
# knot selection, the path.csv reader, the FNV-1a task hash, atomic file writes.
# -> build/lib/libvsahost.a (link before libvsacore.a, plus -lm), and the
#    sanitizer build build/asan/lib/libvsahost.a.

VSAHOST_SRC  := $(sort $(wildcard executor/host/*.c))
VSAHOST_HDR  := $(wildcard executor/host/*.h) $(VSACORE_HDR)
VSAHOST_OBJ  := $(patsubst executor/host/%.c,$(OBJ)/vsahost/%.o,$(VSAHOST_SRC))
VSAHOST_AOBJ := $(patsubst executor/host/%.c,$(ASAN)/obj/vsahost/%.o,$(VSAHOST_SRC))
VSAHOST_LIB  := $(BUILD)/lib/libvsahost.a
VSAHOST_ALIB := $(ASAN)/lib/libvsahost.a
VSAHOST_INC  := -Iexecutor/host -Iexecutor/core
# What a program using the writer links (planner, vsatable, tests).
VSA_HOST_LIBS := $(VSAHOST_LIB) $(VSACORE_LIB) -lm

$(OBJ)/vsahost/%.o: executor/host/%.c $(VSAHOST_HDR)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(VSAHOST_INC) -c $< -o $@

$(ASAN)/obj/vsahost/%.o: executor/host/%.c $(VSAHOST_HDR)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) $(VSAHOST_INC) -c $< -o $@

$(VSAHOST_LIB): $(VSAHOST_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(AR) rcs $@ $^

$(VSAHOST_ALIB): $(VSAHOST_AOBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(AR) rcs $@ $^

ALL_TARGETS += $(VSAHOST_LIB)
