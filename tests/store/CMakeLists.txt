framescope_test(store_test SOURCES store_test.cpp LIBS framescope_store LABELS unit)
