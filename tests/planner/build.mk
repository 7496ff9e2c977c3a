# End-to-end tests of vsaplan plan (both reference tasks) and its input errors.
.PHONY: planner-plan-test
planner-plan-test: $(BIN)/vsaplan $(BIN)/vsatable $(PLANNER_PLOTS)
	$(PY) -m pytest -q -p no:cacheprovider tests/planner/test_plan.py

TEST_TARGETS += planner-plan-test

# The first tasks of the generalisation family (all of them: make bench-planner-family).
.PHONY: planner-family-test
planner-family-test: $(BIN)/vsaplan $(BIN)/vsatable $(PLANNER_PLOTS)
	$(PY) -m pytest -q -s -p no:cacheprovider tests/planner/test_family.py

TEST_TARGETS += planner-family-test
