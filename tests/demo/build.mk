# make demo: plan the gamma = 2 crank (cached until the task file or vsaplan
# changes), write its table, play it through vsaexec against vsafw on vcan
# (in the VM where the kernel lacks SocketCAN), print the summary.
DEMO_TASK := planner/tasks/crank_gamma2.json
DEMO_DIR  := $(BUILD)/demo/crank_gamma2
DEMO_HIL  := $(BUILD)/demo/hil

$(DEMO_DIR)/report.json: $(DEMO_TASK) $(BIN)/vsaplan $(PLANNER_PLOTS)
	$(BIN)/vsaplan plan --task $(DEMO_TASK) --out $(DEMO_DIR)

.PHONY: demo-run
demo-run: $(DEMO_DIR)/report.json $(BIN)/vsaexec $(BIN)/vsafw
	@$(PY) tests/hil/hil.py --script tests/demo/demo_run.sh --bin $(BIN)/vsaexec --bin $(BIN)/vsafw \
	  --in $(DEMO_DIR)/table.bin --in executor/protocol/vsa_drive.eds --out $(DEMO_HIL) --timeout 240 > $(BUILD)/demo/hil.log 2>&1; \
	  rc=$$?; tail -3 $(BUILD)/demo/hil.log; \
	  $(PY) tests/demo/demo_summary.py $(DEMO_DIR) $(DEMO_HIL) && exit $$rc

DEMO_TARGETS += demo-run
