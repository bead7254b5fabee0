framescope_module(scenario SOURCES transform.cpp scenario.cpp bdd100k.cpp
  DEPS framescope_base framescope_config opencv_core)
target_link_libraries(framescope_scenario PRIVATE opencv_imgproc opencv_imgcodecs PkgConfig::TOMLPP
  nlohmann_json::nlohmann_json)
