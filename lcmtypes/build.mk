# lcmtypes: LCM message types (package vsa), generated with lcm-gen.
#  - C:      build/lcmgen/c/vsa_*.{c,h}  (compiled into build/lib/libvsalcm.a)
#  - Java:   build/lcmgen/vsa_types.jar  (class path of lcm-spy: `make spy`)
#  - Python: build/lcmgen/python/vsa/    (used by tests to decode logs)

LCMTYPES_SRC  := $(sort $(wildcard lcmtypes/*.lcm))
LCMGEN        := $(BUILD)/lcmgen
LCMGEN_C_DIR  := $(LCMGEN)/c
LCMGEN_NAMES  := $(patsubst lcmtypes/%.lcm,vsa_%,$(LCMTYPES_SRC))
LCMGEN_C      := $(addprefix $(LCMGEN_C_DIR)/,$(addsuffix .c,$(LCMGEN_NAMES)))
LCMGEN_H      := $(LCMGEN_C:.c=.h)
LCMGEN_STAMP  := $(LCMGEN)/.c.stamp
LCMGEN_OBJ    := $(patsubst $(LCMGEN_C_DIR)/%.c,$(OBJ)/lcmgen/%.o,$(LCMGEN_C))
LCMTYPES_LIB  := $(BUILD)/lib/libvsalcm.a
LCMTYPES_JAR  := $(LCMGEN)/vsa_types.jar
LCM_JAR       := /usr/share/java/lcm.jar
# Generated C code is not written for -Wextra -Werror; keep it warning-visible but not fatal.
LCMGEN_CFLAGS := -std=c11 -O2 -g -Wall -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE

$(LCMGEN_STAMP): $(LCMTYPES_SRC)
	@mkdir -p $(LCMGEN_C_DIR) $(LCMGEN)/python
	lcm-gen -c --c-cpath $(LCMGEN_C_DIR) --c-hpath $(LCMGEN_C_DIR) $(LCMTYPES_SRC)
	lcm-gen -p --ppath $(LCMGEN)/python $(LCMTYPES_SRC)
	@touch $@

$(LCMGEN_C) $(LCMGEN_H): $(LCMGEN_STAMP) ;

$(OBJ)/lcmgen/%.o: $(LCMGEN_C_DIR)/%.c $(LCMGEN_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(LCMGEN_CFLAGS) $(LCM_CFLAGS) -I$(LCMGEN_C_DIR) -c $< -o $@

$(LCMTYPES_LIB): $(LCMGEN_OBJ)
	@mkdir -p $(dir $@)
	$(AR) rcs $@ $^

$(LCMTYPES_JAR): $(LCMTYPES_SRC)
	@rm -rf $(LCMGEN)/java $(LCMGEN)/classes; mkdir -p $(LCMGEN)/java $(LCMGEN)/classes
	lcm-gen -j --jpath $(LCMGEN)/java $(LCMTYPES_SRC)
	javac -nowarn -d $(LCMGEN)/classes -cp $(LCM_JAR) $$(find $(LCMGEN)/java -name '*.java')
	jar cf $@ -C $(LCMGEN)/classes .

.PHONY: lcmtypes spy
lcmtypes: $(LCMTYPES_LIB) $(LCMTYPES_JAR)
ALL_TARGETS += lcmtypes

## spy: start lcm-spy with the project's types (set LCM_DEFAULT_URL for another bus)
spy: $(LCMTYPES_JAR)
	java -Djava.net.preferIPv4Stack=true -cp $(LCM_JAR):/usr/share/java/jchart2d.jar:$(LCMTYPES_JAR) lcm.spy.Spy
