# executor/bench: `make bench` part for the table: the cost of evaluating it with
# the executor's cursor against dense float32 and float64 linear tables of the
# same error, side by side, their sizes, the error budget and the executor's
# step cost, on the synthetic paths and on the planner's reference tables.

TABLE_BENCH := $(BIN)/table_bench
# The planner's reference tasks, planned once into build/bench/ref/<task>
# (table.bin and path.csv; without the certificate, which does not change them).
BENCH_REF_DIR := $(BUILD)/bench/ref
BENCH_REF     := gamma2 gamma10

$(BENCH_REF_DIR)/%/table.bin: planner/tasks/crank_%.json $(BIN)/vsaplan
	@mkdir -p $(BENCH_REF_DIR) && rm -rf $(BENCH_REF_DIR)/$*
	$(BIN)/vsaplan plan --task $< --out $(BENCH_REF_DIR)/$* --quiet --no-plot --no-certificate >/dev/null

# This fragment is read before executor/core and executor/host: name their
# outputs directly (their variables are not set yet at this point).
$(TABLE_BENCH): executor/bench/eval_bench.cc $(wildcard executor/test/*.h executor/host/*.h executor/core/*.h) \
                $(BUILD)/lib/libvsahost.a $(BUILD)/lib/libvsacore.a
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -Iexecutor/test -Iexecutor/host -Iexecutor/core -o $@ executor/bench/eval_bench.cc \
	  $(BUILD)/lib/libvsahost.a $(BUILD)/lib/libvsacore.a -lm

.PHONY: bench-table
bench-table: $(TABLE_BENCH) $(foreach t,$(BENCH_REF),$(BENCH_REF_DIR)/$(t)/table.bin)
	@mkdir -p $(BUILD)/bench
	$(TABLE_BENCH) $(foreach t,$(BENCH_REF),$(t) $(BENCH_REF_DIR)/$(t)) | tee $(BUILD)/bench/table_bench.txt

ALL_TARGETS   += $(TABLE_BENCH)
BENCH_TARGETS += bench-table
