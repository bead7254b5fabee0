framescope_test(base_status_test SOURCES status_test.cpp LIBS framescope_base LABELS unit)
framescope_test(base_jpeg_size_test SOURCES jpeg_size_test.cpp LIBS framescope_base opencv_imgcodecs LABELS unit)
framescope_test(base_hex_test SOURCES hex_test.cpp LIBS framescope_base LABELS unit)
framescope_test(base_read_file_test SOURCES read_file_test.cpp LIBS framescope_base LABELS unit)
