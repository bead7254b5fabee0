framescope_module(hal SOURCES source.cpp video_file_source.cpp image_dir_source.cpp pacer.cpp
  v4l2_frames.cpp v4l2_device.cpp v4l2_source.cpp jpeg_encoder.cpp machine_probes.cpp
  DEPS framescope_base framescope_config framescope_ipc opencv_core)
target_link_libraries(framescope_hal PRIVATE opencv_imgcodecs opencv_videoio opencv_imgproc)
