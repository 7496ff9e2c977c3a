# executor/core: the portable C11 executor core (table reader, CRC, interpolation,
# phase, profiles, state machine, units).
# Host library: build/lib/libvsacore.a; sanitizer build: build/asan/lib/libvsacore.a;
# the Cortex-M4F build, its image and its checks: executor/m4/build.mk.

VSACORE_SRC  := $(sort $(wildcard executor/core/*.c))
VSACORE_HDR  := $(wildcard executor/core/*.h)
VSACORE_OBJ  := $(patsubst executor/core/%.c,$(OBJ)/vsacore/%.o,$(VSACORE_SRC))
VSACORE_AOBJ := $(patsubst executor/core/%.c,$(ASAN)/obj/vsacore/%.o,$(VSACORE_SRC))
VSACORE_LIB  := $(BUILD)/lib/libvsacore.a
VSACORE_ALIB := $(ASAN)/lib/libvsacore.a
VSACORE_INC  := -Iexecutor/core

# Same IEEE-754 operations in the same order on every target: no contraction
# into fused multiply-adds (vsa_interp.c, "Identical on every ... target").
VSACORE_FPFLAGS := -ffp-contract=off

$(OBJ)/vsacore/%.o: executor/core/%.c $(VSACORE_HDR)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(VSACORE_FPFLAGS) -Wshadow -Wstrict-prototypes $(VSACORE_INC) -c $< -o $@

$(ASAN)/obj/vsacore/%.o: executor/core/%.c $(VSACORE_HDR)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(VSACORE_FPFLAGS) $(SANFLAGS) $(VSACORE_INC) -c $< -o $@

$(VSACORE_LIB): $(VSACORE_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(AR) rcs $@ $^

$(VSACORE_ALIB): $(VSACORE_AOBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(AR) rcs $@ $^

ALL_TARGETS  += $(VSACORE_LIB)
