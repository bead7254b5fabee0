# Its own binary: it counts every allocation of the process.
framescope_test(daemon_allocation_test SOURCES allocation_test.cpp
  LIBS framescope_pipeline framescope_alloc_counter LABELS unit)
framescope_test(looped_budget_test SOURCES looped_budget_test.cpp LIBS framescope_pipeline
  LABELS unit)
framescope_test(retention_test SOURCES retention_test.cpp
  LIBS framescope_pipeline framescope_store opencv_imgcodecs LABELS unit)
framescope_test(kernel_statistics_test SOURCES kernel_statistics_test.cpp
  LIBS framescope_pipeline framescope_store LABELS unit)
