framescope_test(hal_file_source_test SOURCES file_source_test.cpp jpeg_encoder_test.cpp machine_probes_test.cpp LIBS framescope_hal opencv_imgcodecs
  LABELS unit)
framescope_test(hal_v4l2_frames_test SOURCES v4l2_frames_test.cpp
  LIBS framescope_hal opencv_imgcodecs opencv_imgproc opencv_videoio LABELS unit)
# The private pieces of hal/ that need no device.
target_include_directories(hal_v4l2_frames_test PRIVATE ${PROJECT_SOURCE_DIR}/hal)
