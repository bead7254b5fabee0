framescope_test(transform_test SOURCES transform_test.cpp LIBS framescope_scenario LABELS unit)
framescope_test(scenario_test SOURCES scenario_test.cpp LIBS framescope_scenario LABELS unit)
