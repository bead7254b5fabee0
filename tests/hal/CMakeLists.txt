framescope_test(hal_file_source_test SOURCES file_source_test.cpp LIBS framescope_hal opencv_imgcodecs
  LABELS unit)
