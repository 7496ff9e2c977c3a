# End-to-end tests of vsaplan plan (both reference tasks) and its input errors.
.PHONY: planner-plan-test
planner-plan-test: $(BIN)/vsaplan $(BIN)/vsatable $(PLANNER_PLOTS)
	$(PY) -m pytest -q -p no:cacheprovider tests/planner/test_plan.py

TEST_TARGETS += planner-plan-test
