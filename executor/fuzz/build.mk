# executor/fuzz: libFuzzer targets for the table reader and the executor state
# machine, built with Debian's clang and ASan/UBSan. `make test` runs the reader
# for FUZZ_SMOKE_SECONDS (60, fuzz-smoke) and the state machine for
# EXEC_FUZZ_SECONDS (15, fuzz-exec-smoke); `make fuzz` runs each for FUZZ_SECONDS (600).
# Both print libFuzzer's execution count. Seeds: tables of the two synthetic
# reference paths, written by vsatable into build/fuzz/table/seeds.

FUZZ_CC            ?= clang
FUZZ_SMOKE_SECONDS ?= 60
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

$(TABLE_FUZZ_SEEDS)/.stamp: $(BIN)/vsatable executor/tools/synth_path.py
	@mkdir -p $(dir $@)
	for w in A B; do \
	  python3 executor/tools/synth_path.py $$w $(TABLE_FUZZ_SEEDS)/path$$w.csv 401 && \
	  $(BIN)/vsatable build --csv $(TABLE_FUZZ_SEEDS)/path$$w.csv --out $(TABLE_FUZZ_SEEDS)/table$$w.bin >/dev/null && \
	  rm $(TABLE_FUZZ_SEEDS)/path$$w.csv || exit 1; \
	done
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

TEST_TARGETS += fuzz-smoke fuzz-exec-smoke
FUZZ_TARGETS += fuzz-table fuzz-exec
