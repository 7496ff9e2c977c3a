# make soak (not part of `make test`): vsaexec against vsafw for SOAK_S seconds
# (default 600) at 1 kHz on the user-space loopback bus, in a private network
# namespace for LCM; prints a summary (cycle count, phase drift, VmRSS, overruns
# and causes, tracking error) and fails on exactness, drift, RSS growth or a bad
# exit. Outputs in build/soak/. See tests/soak/README.md.
# SOAK_TABLE=FILE or SOAK_TABLE=synthetic replaces the planner's crank table.
SOAK_S ?= 600
SOAK_OUT := $(BUILD)/soak
SOAK_DEPS := $(BIN)/vsaexec $(BIN)/vsafw $(BIN)/vsatable $(BUILD)/lcmgen/.c.stamp
ifeq ($(SOAK_TABLE),)
SOAK_DEPS += $(BUILD)/demo/crank_gamma2/report.json
endif

.PHONY: soak-run
soak-run: $(SOAK_DEPS)
	$(PY) tests/soak/soak.py --duration $(SOAK_S) --out $(SOAK_OUT)

SOAK_TARGETS += soak-run
