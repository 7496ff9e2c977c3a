# executor/core: the portable C11 executor core (table reader, CRC, interpolation,
# phase, profiles, state machine, units).
# Host library: build/lib/libvsacore.a; sanitizer build: build/asan/lib/libvsacore.a;
# Cortex-M4F cross build: `make m4` -> build/m4/libvsacore.a (also part of `make test`).

VSACORE_SRC  := $(sort $(wildcard executor/core/*.c))
VSACORE_HDR  := $(wildcard executor/core/*.h)
VSACORE_OBJ  := $(patsubst executor/core/%.c,$(OBJ)/vsacore/%.o,$(VSACORE_SRC))
VSACORE_AOBJ := $(patsubst executor/core/%.c,$(ASAN)/obj/vsacore/%.o,$(VSACORE_SRC))
VSACORE_MOBJ := $(patsubst executor/core/%.c,$(BUILD)/m4/obj/%.o,$(VSACORE_SRC))
VSACORE_LIB  := $(BUILD)/lib/libvsacore.a
VSACORE_ALIB := $(ASAN)/lib/libvsacore.a
VSACORE_MLIB := $(BUILD)/m4/libvsacore.a
VSACORE_INC  := -Iexecutor/core

M4_CC     ?= arm-none-eabi-gcc
M4_AR     ?= arm-none-eabi-ar
M4_SIZE   ?= arm-none-eabi-size
M4_NM     ?= arm-none-eabi-nm
M4_CFLAGS := -std=c11 -Os -g $(WARN) -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 \
             -ffreestanding -ffunction-sections -fdata-sections
# Symbols the cross-built core may leave undefined: compiler support only.
M4_ALLOWED_UNDEF := ^(__aeabi_[a-z0-9_]+|memcpy|memset|memmove)$$

$(OBJ)/vsacore/%.o: executor/core/%.c $(VSACORE_HDR)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -Wshadow -Wstrict-prototypes $(VSACORE_INC) -c $< -o $@

$(ASAN)/obj/vsacore/%.o: executor/core/%.c $(VSACORE_HDR)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) $(VSACORE_INC) -c $< -o $@

$(BUILD)/m4/obj/%.o: executor/core/%.c $(VSACORE_HDR)
	@mkdir -p $(dir $@)
	$(M4_CC) $(M4_CFLAGS) $(VSACORE_INC) -c $< -o $@

$(VSACORE_LIB): $(VSACORE_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(AR) rcs $@ $^

$(VSACORE_ALIB): $(VSACORE_AOBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(AR) rcs $@ $^

$(VSACORE_MLIB): $(VSACORE_MOBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(M4_AR) rcs $@ $^

## m4: cross-compile the core for Cortex-M4F, print flash/RAM, refuse malloc/stdio
.PHONY: m4
m4: $(VSACORE_MLIB)
	@echo "m4: $(VSACORE_MLIB) (arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -Os -ffreestanding)"
	@$(M4_SIZE) -t $(VSACORE_MLIB)
	@$(M4_SIZE) -t $(VSACORE_MLIB) | awk '/TOTALS/ {printf "m4: core flash (text+data) %d bytes, static RAM (data+bss) %d bytes\n", $$1+$$2, $$2+$$3}'
	@printf '#include "vsa_exec.h"\nchar vsa_sizeof_exec[sizeof(vsa_exec)];\nchar vsa_sizeof_table[sizeof(vsa_table)];\n' > $(BUILD)/m4/sizes.c
	@$(M4_CC) $(M4_CFLAGS) -fno-common $(VSACORE_INC) -c $(BUILD)/m4/sizes.c -o $(BUILD)/m4/sizes.o
	@e=$$($(M4_NM) -S $(BUILD)/m4/sizes.o | awk '/vsa_sizeof_exec/ {print $$2}'); \
	  t=$$($(M4_NM) -S $(BUILD)/m4/sizes.o | awk '/vsa_sizeof_table/ {print $$2}'); \
	  echo "m4: caller-owned RAM: vsa_exec $$((16#$$e)) bytes, vsa_table $$((16#$$t)) bytes (the table itself is read in place, e.g. from flash)"
	@$(M4_NM) --defined-only $(VSACORE_MLIB) | awk 'NF==3 {print $$3}' | sort -u > $(BUILD)/m4/defined.txt; \
	  $(M4_NM) -u $(VSACORE_MLIB) | awk 'NF==2 {print $$2}' | sort -u | comm -23 - $(BUILD)/m4/defined.txt > $(BUILD)/m4/undefined.txt; \
	  bad=$$(grep -Ev '$(M4_ALLOWED_UNDEF)' $(BUILD)/m4/undefined.txt || true); \
	  if grep -Eq '^(malloc|calloc|realloc|free|printf|fprintf|sprintf|snprintf|puts|putchar|fopen|fwrite|_sbrk)$$' $(BUILD)/m4/undefined.txt; then \
	    echo "m4: FAILED: the core references malloc/free or stdio"; exit 1; fi; \
	  if [ -n "$$bad" ]; then echo "m4: FAILED: the core references symbols outside freestanding C:"; echo "$$bad"; exit 1; fi; \
	  echo "m4: OK, external symbols (compiler support only): $$(tr '\n' ' ' < $(BUILD)/m4/undefined.txt)"

ALL_TARGETS  += $(VSACORE_LIB)
TEST_TARGETS += m4
