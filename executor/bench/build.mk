# executor/bench: `make bench` part for the table: evaluation cost against a naive
# dense float64 linear table of the same error, side by side, and both sizes.

TABLE_BENCH := $(BIN)/table_bench

# This fragment is read before executor/core and executor/host: name their
# outputs directly (their variables are not set yet at this point).
$(TABLE_BENCH): executor/bench/eval_bench.cc $(wildcard executor/test/*.h executor/host/*.h executor/core/*.h) \
                $(BUILD)/lib/libvsahost.a $(BUILD)/lib/libvsacore.a
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) -Iexecutor/test -Iexecutor/host -Iexecutor/core -o $@ executor/bench/eval_bench.cc \
	  $(BUILD)/lib/libvsahost.a $(BUILD)/lib/libvsacore.a -lm

.PHONY: bench-table
bench-table: $(TABLE_BENCH)
	@mkdir -p $(BUILD)/bench
	$(TABLE_BENCH) | tee $(BUILD)/bench/table_bench.txt

ALL_TARGETS   += $(TABLE_BENCH)
BENCH_TARGETS += bench-table
