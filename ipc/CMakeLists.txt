find_package(nlohmann_json 3.10 REQUIRED)
framescope_module(ipc SOURCES notifier.cpp control_protocol.cpp
  DEPS framescope_base nlohmann_json::nlohmann_json Threads::Threads)
