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
