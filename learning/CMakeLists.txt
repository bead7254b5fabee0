framescope_module(learning
  SOURCES box.cpp average_precision.cpp replay.cpp targets.cpp head.cpp head_gradient.cpp trainer.cpp manifest.cpp json_file.cpp validation.cpp training_set.cpp detection_cadence.cpp idle_monitor.cpp promotion.cpp
  DEPS framescope_base framescope_config framescope_store framescope_valuation Eigen3::Eigen nlohmann_json::nlohmann_json)
target_link_libraries(framescope_learning PRIVATE opencv_imgcodecs)
