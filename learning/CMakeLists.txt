framescope_module(learning
  SOURCES box.cpp average_precision.cpp replay.cpp targets.cpp head.cpp trainer.cpp manifest.cpp json_file.cpp
  DEPS framescope_base Eigen3::Eigen nlohmann_json::nlohmann_json)
