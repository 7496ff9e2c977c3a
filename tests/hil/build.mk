# vcan hardware-in-the-loop tests (tests/hil/README.md).
# make hil runs them alone; make test runs them with everything else.
HIL_SRC   := tests/hil
HIL_BUILD := $(BUILD)/hil
HIL_PYTEST = $(PY) -m pytest -q -p no:cacheprovider -rs

# Static helpers that run inside the initramfs (or directly on a vcan host).
$(HIL_BUILD)/canpingpong: $(HIL_SRC)/src/canpingpong.c
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -static -o $@ $<

.PHONY: hil-selftest
## hil-selftest: the harness itself: CAN_RAW sockets, candump, LCM, and python-canopen (host Python) on vcan0 (in the VM here)
hil-selftest: $(HIL_BUILD)/canpingpong $(HIL_BUILD)/canecho $(HIL_BUILD)/hilctl lcmtypes
	@$(HIL_PYTEST) $(HIL_SRC)/test_selftest.py; rc=$$?; \
	  $(PY) $(HIL_SRC)/hil.py --summaries $(HIL_BUILD)/selftest $(HIL_BUILD)/selftest-canopen; exit $$rc

# The project's SocketCAN transport (executor/can) on vcan0: own echo told from a peer's frame.
$(HIL_BUILD)/canecho: $(HIL_SRC)/src/canecho.c $(CAN_SRC) $(CAN_HDRS)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -static -o $@ $< $(CAN_SRC)

ALL_TARGETS  += $(HIL_BUILD)/canpingpong $(HIL_BUILD)/canecho
HIL_TARGETS  += hil-selftest
TEST_TARGETS += hil-selftest

# The scenarios' LCM hand on the executor (state, wait, control), linked against
# the project's generated types (lcmtypes/build.mk) and liblcm.
$(HIL_BUILD)/hilctl: $(HIL_SRC)/src/hilctl.c $(LCMTYPES_LIB)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) $(LCM_CFLAGS) -isystem $(LCMGEN_C_DIR) -o $@ $< $(LCMTYPES_LIB) $(LCM_LIBS)

ALL_TARGETS  += $(HIL_BUILD)/hilctl

.PHONY: hil-scenarios
## hil-scenarios: the HIL scenarios on CANopen: build/bin/vsaexec against build/bin/vsafw's CiA 402 drives on vcan0
hil-scenarios: $(BIN)/vsaexec $(BIN)/vsafw $(BIN)/vsatable $(HIL_BUILD)/hilctl lcmtypes
	@$(HIL_PYTEST) -s $(HIL_SRC)/test_scenarios.py; rc=$$?; \
	  $(PY) $(HIL_SRC)/hil.py --summaries $(HIL_BUILD)/scenarios; exit $$rc

HIL_TARGETS  += hil-scenarios
TEST_TARGETS += hil-scenarios

.PHONY: fault-matrix
## fault-matrix: the fault matrix of the last `make hil-scenarios` into the docs (executor/FAULT_MATRIX.md)
fault-matrix:
	$(PY) $(HIL_SRC)/fault_matrix.py --results $(HIL_BUILD)/fault_matrix --out executor/FAULT_MATRIX.md \
	  --source " of the run of $$(date -u +%Y-%m-%d)"
