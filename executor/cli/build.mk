# executor/cli: command-line value parsers shared by vsaexec, vsafw and vsatable
# (cli_args.h): build/lib/libvsacli.a.

CLI_DIR  := executor/cli
CLI_INC  := -I$(CLI_DIR)
CLI_HDRS := $(CLI_DIR)/cli_args.h
CLI_LIB  := $(BUILD)/lib/libvsacli.a

$(OBJ)/cli/cli_args.o: $(CLI_DIR)/cli_args.c $(CLI_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c $< -o $@

$(CLI_LIB): $(OBJ)/cli/cli_args.o
	@mkdir -p $(dir $@)
	rm -f $@ && $(AR) rcs $@ $^

ALL_TARGETS += $(CLI_LIB)

# GoogleTest of the parsers, plain and under ASan/UBSan: `make cli-args-test` (in `make test`).
CLI_TEST  := $(BIN)/cli_args_tests
CLI_ATEST := $(ASAN)/bin/cli_args_tests

$(ASAN)/obj/cli/cli_args.o: $(CLI_DIR)/cli_args.c $(CLI_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(SANFLAGS) -c $< -o $@

$(CLI_TEST): $(CLI_DIR)/test/cli_args_test.cc $(CLI_LIB) $(CLI_HDRS)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(CLI_INC) -o $@ $(CLI_DIR)/test/cli_args_test.cc $(CLI_LIB) $(GTEST_LIBS)

$(CLI_ATEST): $(CLI_DIR)/test/cli_args_test.cc $(ASAN)/obj/cli/cli_args.o $(CLI_HDRS)
	@mkdir -p $(dir $@)
	$(CXX) $(CXXFLAGS) $(SANFLAGS) $(CLI_INC) -o $@ $(CLI_DIR)/test/cli_args_test.cc $(ASAN)/obj/cli/cli_args.o $(GTEST_LIBS)

.PHONY: cli-args-test
cli-args-test: $(CLI_TEST) $(CLI_ATEST)
	$(CLI_TEST)
	$(SAN_RUN) $(CLI_ATEST)

ALL_TARGETS  += $(CLI_TEST)
TEST_TARGETS += cli-args-test
