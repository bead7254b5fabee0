framescope_test(transform_test SOURCES transform_test.cpp LIBS framescope_scenario LABELS unit)
