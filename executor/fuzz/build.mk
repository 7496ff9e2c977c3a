# executor/fuzz: libFuzzer targets for the table reader, the executor state
# machine and the LCM control message checks, built with Debian's clang and
# ASan/UBSan. `make test` runs the reader for FUZZ_SMOKE_SECONDS (20, fuzz-smoke),
# the state machine for EXEC_FUZZ_SECONDS (15, fuzz-exec-smoke) and the control
# checks for CONTROL_FUZZ_SECONDS (15, fuzz-control-smoke); `make fuzz` runs each
# for FUZZ_SECONDS (600). All print libFuzzer's execution count. Seeds: tables of
# the two synthetic reference paths, written by vsatable into build/fuzz/table/seeds,
# and a format version 1 table (executor/test/data/table_v1.bin);
# encoded control messages, written by control_seeds.c into build/fuzz/control/seeds.

FUZZ_CC            ?= clang
FUZZ_SMOKE_SECONDS ?= 20
FUZZ_SECONDS       ?= 600
TABLE_FUZZ         := $(BUILD)/fuzz/table/table_fuzz
TABLE_FUZZ_SEEDS   := $(BUILD)/fuzz/table/seeds
TABLE_FUZZ_CORPUS  := $(BUILD)/fuzz/table/corpus
TABLE_FUZZ_FLAGS   := -std=c11 -g -O1 -Wall -Wextra -Werror -fsanitize=fuzzer,address,undefined \
                      -fno-sanitize-recover=all -fno-omit-frame-pointer

# This fragment is read before executor/core and executor/tools: name their
# files directly (their variables are not set yet at this point).
TABLE_FUZZ_CORE := $(sort $(wildcard executor/core/*.c))

$(TABLE_FUZZ): executor/fuzz/table_fuzz.c $(TABLE_FUZZ_CORE) $(wildcard executor/core/*.h)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(TABLE_FUZZ_FLAGS) -Iexecutor/core -o $@ executor/fuzz/table_fuzz.c $(TABLE_FUZZ_CORE)

$(TABLE_FUZZ_SEEDS)/.stamp: $(BIN)/vsatable executor/tools/synth_path.py executor/test/data/table_v1.bin
	@mkdir -p $(dir $@)
	for w in A B; do \
	  python3 executor/tools/synth_path.py $$w $(TABLE_FUZZ_SEEDS)/path$$w.csv 401 && \
	  $(BIN)/vsatable build --csv $(TABLE_FUZZ_SEEDS)/path$$w.csv --out $(TABLE_FUZZ_SEEDS)/table$$w.bin >/dev/null && \
	  rm $(TABLE_FUZZ_SEEDS)/path$$w.csv || exit 1; \
	done
	cp executor/test/data/table_v1.bin $(TABLE_FUZZ_SEEDS)/table_v1.bin
	touch $@


.PHONY: fuzz-smoke fuzz-table
fuzz-smoke: $(TABLE_FUZZ) $(TABLE_FUZZ_SEEDS)/.stamp
	$(call run-libfuzzer,$(TABLE_FUZZ),$(BUILD)/fuzz/table,table reader,$(FUZZ_SMOKE_SECONDS),8192,$(TABLE_FUZZ_SEEDS))
fuzz-table: $(TABLE_FUZZ) $(TABLE_FUZZ_SEEDS)/.stamp
	$(call run-libfuzzer,$(TABLE_FUZZ),$(BUILD)/fuzz/table,table reader,$(FUZZ_SECONDS),8192,$(TABLE_FUZZ_SEEDS))

# The state machine under arbitrary inputs (exec_fuzz.c); the writer (host
# sources) builds its tables at start-up.
EXEC_FUZZ        := $(BUILD)/fuzz/exec/exec_fuzz
EXEC_FUZZ_SECONDS ?= 15
TABLE_FUZZ_HOST  := $(sort $(wildcard executor/host/*.c))

$(EXEC_FUZZ): executor/fuzz/exec_fuzz.c $(TABLE_FUZZ_CORE) $(TABLE_FUZZ_HOST) $(wildcard executor/core/*.h executor/host/*.h)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(TABLE_FUZZ_FLAGS) -D_DEFAULT_SOURCE -Iexecutor/core -Iexecutor/host -o $@ executor/fuzz/exec_fuzz.c \
	  $(TABLE_FUZZ_CORE) $(TABLE_FUZZ_HOST) -lm


.PHONY: fuzz-exec-smoke fuzz-exec
fuzz-exec-smoke: $(EXEC_FUZZ)
	$(call run-libfuzzer,$(EXEC_FUZZ),$(BUILD)/fuzz/exec,executor state machine,$(EXEC_FUZZ_SECONDS),256)
fuzz-exec: $(EXEC_FUZZ)
	$(call run-libfuzzer,$(EXEC_FUZZ),$(BUILD)/fuzz/exec,executor state machine,$(FUZZ_SECONDS),256)

# The control message checks (executor/linux/control_msg.c) under arbitrary bytes
# (control_fuzz.c), with lcm-gen's vsa_control_t decoder instrumented too. Like
# the core, the LCM types' rules (lcmtypes/build.mk) and executor/linux's are read
# after this fragment: the generated files are named directly.
CONTROL_FUZZ         := $(BUILD)/fuzz/control/control_fuzz
CONTROL_FUZZ_SEEDER  := $(BUILD)/fuzz/control/control_seeds
CONTROL_FUZZ_SEEDS   := $(BUILD)/fuzz/control/seeds
CONTROL_FUZZ_SECONDS ?= 15
CONTROL_FUZZ_GEN     := $(BUILD)/lcmgen/c
CONTROL_FUZZ_TYPE    := $(BUILD)/fuzz/control/vsa_control_t.o
# the executor the fuzzer plays, and the seeds address
CONTROL_FUZZ_ID      := -DCTL_FUZZ_NAME='"vsa0"' -DCTL_FUZZ_RUN_ID=7318349394477056LL

$(CONTROL_FUZZ_TYPE): $(BUILD)/lcmgen/.c.stamp
	@mkdir -p $(dir $@)
	$(FUZZ_CC) -std=c11 -g -O1 -w -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all \
	  -fno-omit-frame-pointer $(LCM_CFLAGS) -I$(CONTROL_FUZZ_GEN) -c $(CONTROL_FUZZ_GEN)/vsa_control_t.c -o $@

$(CONTROL_FUZZ): executor/fuzz/control_fuzz.c executor/linux/control_msg.c executor/linux/control_msg.h \
                 executor/linux/runtime.h $(CONTROL_FUZZ_TYPE)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(TABLE_FUZZ_FLAGS) $(CONTROL_FUZZ_ID) $(LCM_CFLAGS) -Iexecutor/linux -isystem $(CONTROL_FUZZ_GEN) -o $@ \
	  executor/fuzz/control_fuzz.c executor/linux/control_msg.c $(CONTROL_FUZZ_TYPE) $(LCM_LIBS)

$(CONTROL_FUZZ_SEEDS)/.stamp: executor/fuzz/control_seeds.c $(BUILD)/lib/libvsalcm.a
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(CONTROL_FUZZ_ID) $(LCM_CFLAGS) -isystem $(CONTROL_FUZZ_GEN) -o $(CONTROL_FUZZ_SEEDER) $< \
	  $(BUILD)/lib/libvsalcm.a $(LCM_LIBS)
	$(CONTROL_FUZZ_SEEDER) $(CONTROL_FUZZ_SEEDS)
	touch $@

.PHONY: fuzz-control-smoke fuzz-control
fuzz-control-smoke: $(CONTROL_FUZZ) $(CONTROL_FUZZ_SEEDS)/.stamp
	$(call run-libfuzzer,$(CONTROL_FUZZ),$(BUILD)/fuzz/control,LCM control messages,$(CONTROL_FUZZ_SECONDS),1024,$(CONTROL_FUZZ_SEEDS))
fuzz-control: $(CONTROL_FUZZ) $(CONTROL_FUZZ_SEEDS)/.stamp
	$(call run-libfuzzer,$(CONTROL_FUZZ),$(BUILD)/fuzz/control,LCM control messages,$(FUZZ_SECONDS),1024,$(CONTROL_FUZZ_SEEDS))

TEST_TARGETS += fuzz-smoke fuzz-exec-smoke fuzz-control-smoke
FUZZ_TARGETS += fuzz-table fuzz-exec fuzz-control
