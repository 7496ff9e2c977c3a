# executor/m4: the executor core for the Cortex-M4F, linked into a small image
# that runs on QEMU's mps2-an386 and is compared tick by tick with the host build
# of the same sources (executor/m4/README.md).
#
#   make m4          cross-compile the core, link the image (startup, vector table,
#                    the scenario of run.c on a table in flash), report its flash
#                    from the linker map and its RAM, and fail when the image links
#                    any double-precision routine (M4_NO_DOUBLE=0: report only)
#   make m4-test     m4, then the image in QEMU with the instruction-counting plugin,
#                    the host build, the byte-for-byte comparison and the figures
#                    (part of `make test`; fails on any difference)
#   make bench-m4    the same on the reference tables of the planner (`make bench`)
#   make m4-profile  one region's instructions per function (M4_REGION="step RUN")

M4_CC     ?= arm-none-eabi-gcc
M4_AR     ?= arm-none-eabi-ar
M4_NM     ?= arm-none-eabi-nm
M4_OBJDUMP ?= arm-none-eabi-objdump
M4_QEMU   ?= qemu-system-arm
M4_DIR    := $(BUILD)/m4
M4_ARCH   := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
M4_CFLAGS := -std=c11 -Os -g $(WARN) $(M4_ARCH) -ffreestanding -ffunction-sections -fdata-sections \
             $(VSACORE_FPFLAGS)
# The double view of the table and the phase (vsa_config.h): host tools only;
# the image's core computes in integers and binary32 and needs none of it.
M4_DOUBLE_VIEW ?= 0
# The MCU profile: table hot swap (VSA_HOT_SWAP, vsa_config.h) left out of the
# image, which SYSTEM.md does not ask of the core (README.md, "Flash"); 1 builds
# the whole core. The host build the image is compared with has the same profile.
M4_HOT_SWAP ?= 0
M4_PROFILE := -DVSA_DOUBLE_VIEW=$(M4_DOUBLE_VIEW) -DVSA_HOT_SWAP=$(M4_HOT_SWAP)
# 1: the image must contain no soft-float double routine (__aeabi_d*, the
# conversions to and from double, and the libgcc helpers built on them such as
# __aeabi_f2ulz); `make m4` fails otherwise. 0: reported only.
M4_NO_DOUBLE ?= 1
# The table in flash for `make m4-test`: synthetic path B (two joints turn like a
# crank), built by vsatable.
M4_TABLE  ?= $(M4_DIR)/tableB.bin

M4_CORE_OBJ := $(patsubst executor/core/%.c,$(M4_DIR)/obj/%.o,$(VSACORE_SRC))
M4_LIB      := $(M4_DIR)/libvsacore.a
# The CANopen frame and PDO encoders of one command period (executor/canopen), counted apart from the core.
M4_CO_SRC   := executor/canopen/co_frame.c executor/canopen/co_pdo.c executor/canopen/co_od.c
M4_CO_OBJ   := $(patsubst executor/canopen/%.c,$(M4_DIR)/co/%.o,$(M4_CO_SRC))
M4_FW_OBJ   := $(M4_DIR)/fw/platform_m4.o $(M4_DIR)/fw/run.o $(M4_DIR)/fw/marks.o $(M4_CO_OBJ)
M4_IMAGE    := $(M4_DIR)/vsa_m4.elf
M4_HOST     := $(M4_DIR)/run_host
M4_PLUGIN   := $(M4_DIR)/insn_count.so
M4_FW_INC   := -Iexecutor/m4 -Iexecutor/core -Iexecutor/canopen
M4_CHECK    := python3 executor/m4/m4_check.py

# The compiler and its flags, kept in a file that changes only when they do, so
# that another M4_DOUBLE_VIEW (or compiler) rebuilds every object.
M4_FLAGS_FILE := $(M4_DIR)/flags
$(M4_FLAGS_FILE): FORCE
	@mkdir -p $(dir $@)
	@echo '$(M4_CC) $(M4_CFLAGS) $(M4_PROFILE)' | cmp -s - $@ || \
	  echo '$(M4_CC) $(M4_CFLAGS) $(M4_PROFILE)' > $@

$(M4_DIR)/obj/%.o: executor/core/%.c $(VSACORE_HDR) $(M4_FLAGS_FILE)
	@mkdir -p $(dir $@)
	$(M4_CC) $(M4_CFLAGS) $(M4_PROFILE) $(VSACORE_INC) -c $< -o $@

$(M4_LIB): $(M4_CORE_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && $(M4_AR) rcs $@ $^

$(M4_DIR)/fw/%.o: executor/m4/%.c executor/m4/platform.h $(VSACORE_HDR) $(M4_FLAGS_FILE)
	@mkdir -p $(dir $@)
	$(M4_CC) $(M4_CFLAGS) $(M4_PROFILE) $(M4_FW_INC) -c $< -o $@

$(M4_DIR)/co/%.o: executor/canopen/%.c $(wildcard executor/canopen/*.h) $(M4_FLAGS_FILE)
	@mkdir -p $(dir $@)
	$(M4_CC) $(M4_CFLAGS) -Iexecutor/canopen -c $< -o $@

$(M4_DIR)/fw/marks.o: executor/m4/marks.S
	@mkdir -p $(dir $@)
	$(M4_CC) $(M4_ARCH) -c $< -o $@

$(M4_DIR)/tableB.bin: $(BIN)/vsatable executor/tools/synth_path.py
	@mkdir -p $(dir $@)
	python3 executor/tools/synth_path.py B $(M4_DIR)/pathB.csv 401
	$(BIN)/vsatable build --csv $(M4_DIR)/pathB.csv --out $@ >/dev/null

# The table is assembled into the image by name: the name is kept in a file
# that changes only when M4_TABLE does, so another table relinks the image.
$(M4_DIR)/fw/table.name: FORCE
	@mkdir -p $(dir $@)
	@echo '$(abspath $(M4_TABLE))' | cmp -s - $@ || echo '$(abspath $(M4_TABLE))' > $@

$(M4_DIR)/fw/table.o: executor/m4/table.S $(M4_TABLE) $(M4_DIR)/fw/table.name
	$(M4_CC) $(M4_ARCH) -DVSA_M4_TABLE='"$(abspath $(M4_TABLE))"' -c $< -o $@

$(M4_IMAGE): $(M4_LIB) $(M4_FW_OBJ) $(M4_DIR)/fw/table.o executor/m4/m4.ld
	$(M4_CC) $(M4_CFLAGS) -nostartfiles -nostdlib -T executor/m4/m4.ld -Wl,--gc-sections \
	  -Wl,-Map=$(M4_DIR)/vsa_m4.map -o $@ $(M4_FW_OBJ) $(M4_DIR)/fw/table.o $(M4_LIB) -lgcc

# The host build of the same scenario and core sources (the host's core flags),
# in the image's profile (M4_HOT_SWAP; the double view stays the host's).
$(M4_HOST): executor/m4/run.c executor/m4/platform_host.c executor/m4/platform.h executor/m4/table.S $(M4_CO_SRC) \
            $(M4_TABLE) $(M4_DIR)/fw/table.name $(VSACORE_SRC) $(VSACORE_HDR) $(M4_FLAGS_FILE)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(VSACORE_FPFLAGS) -DVSA_HOT_SWAP=$(M4_HOT_SWAP) $(M4_FW_INC) \
	  -DVSA_M4_TABLE='"$(abspath $(M4_TABLE))"' -o $@ \
	  executor/m4/run.c executor/m4/platform_host.c executor/m4/table.S $(M4_CO_SRC) $(VSACORE_SRC)

$(M4_PLUGIN): executor/m4/insn_count.c
	@mkdir -p $(dir $@)
	$(CC) -std=c11 -O2 $(WARN) -D_POSIX_C_SOURCE=200809L -shared -fPIC -o $@ $<

## m4: link the Cortex-M4F image, report flash and RAM, refuse any double-precision routine
.PHONY: m4 m4-test bench-m4
m4: $(M4_IMAGE)
	@$(M4_CHECK) image --elf $(M4_IMAGE) --map $(M4_DIR)/vsa_m4.map --core-dir $(M4_DIR)/obj \
	  --no-double $(M4_NO_DOUBLE) --nm $(M4_NM) --objdump $(M4_OBJDUMP)

## m4-test: the image in QEMU against the host build, tick by tick; instructions per tick
m4-test: m4 $(M4_HOST) $(M4_PLUGIN)
	@$(M4_CHECK) run --elf $(M4_IMAGE) --host $(M4_HOST) --plugin $(M4_PLUGIN) --qemu $(M4_QEMU) \
	  --nm $(M4_NM) --out $(M4_DIR)/run

## m4-profile: where one region's instructions go, per function (M4_REGION, default "step RUN")
M4_REGION ?= step RUN
.PHONY: m4-profile
m4-profile: m4 $(M4_HOST) $(M4_PLUGIN)
	@$(M4_CHECK) profile --elf $(M4_IMAGE) --host $(M4_HOST) --plugin $(M4_PLUGIN) --qemu $(M4_QEMU) \
	  --nm $(M4_NM) --addr2line arm-none-eabi-addr2line --region '$(M4_REGION)' --out $(M4_DIR)/profile

# The planner's reference tables (executor/bench/build.mk plans them).
M4_REF_DIR := $(BENCH_REF_DIR)

## bench-m4: flash and instructions per tick on the reference tables (gamma = 2, 10)
bench-m4: $(M4_REF_DIR)/gamma2/table.bin $(M4_REF_DIR)/gamma10/table.bin $(M4_PLUGIN)
	@for t in gamma2 gamma10; do \
	  $(MAKE) --no-print-directory m4-test M4_TABLE=$(M4_REF_DIR)/$$t/table.bin | sed "s/^m4/m4 [$$t]/"; \
	  [ $${PIPESTATUS[0]} -eq 0 ] || exit 1; \
	done

.PHONY: FORCE
FORCE:

TEST_TARGETS  += m4-test
BENCH_TARGETS += bench-m4
