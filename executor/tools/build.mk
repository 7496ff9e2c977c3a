# executor/tools: the table tool build/bin/vsatable (validate, info, dump, diff,
# plot, build, deploy) and its tests (`make vsatable-test deploy-kill-test`, part
# of `make test`).

VSATABLE     := $(BIN)/vsatable
VSATABLE_DEFS := -DVSATABLE_PLOT_SCRIPT='"$(abspath executor/tools/plot_table.py)"' \
                 -DVSATABLE_PYTHON='"$(abspath $(PY))"'

$(VSATABLE): executor/tools/vsatable.c $(VSAHOST_HDR) $(VSAHOST_LIB) $(VSACORE_LIB) $(CLI_LIB) $(CLI_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(VSATABLE_DEFS) $(VSAHOST_INC) $(CLI_INC) -o $@ executor/tools/vsatable.c $(CLI_LIB) $(VSA_HOST_LIBS)

.PHONY: vsatable-test
vsatable-test: $(VSATABLE)
	VSATABLE=$(abspath $(VSATABLE)) $(PY) -m pytest -q executor/tools/test_vsatable.py

# deploy killed with SIGKILL at each of its system calls (strace) and at random
# moments; prints how many kills landed in each phase of the install.
.PHONY: deploy-kill-test
deploy-kill-test: $(VSATABLE)
	VSATABLE=$(abspath $(VSATABLE)) $(PY) -m pytest -q -s executor/tools/test_deploy_kill.py

ALL_TARGETS  += $(VSATABLE)
TEST_TARGETS += vsatable-test deploy-kill-test
