framescope_test(base_status_test SOURCES status_test.cpp LIBS framescope_base LABELS unit)
