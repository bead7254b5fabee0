# The tests' raw HTTPS clients and scripted oracles (the product does not use it).
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
find_package(OpenSSL REQUIRED)  # hostile_clients_test speaks TLS by hand
framescope_test(breaker_test SOURCES breaker_test.cpp LIBS framescope_oracle LABELS unit)
framescope_test(oip_test SOURCES oip_test.cpp LIBS framescope_oracle framescope_alloc_counter
  LABELS unit)
framescope_test(detector_test SOURCES detector_test.cpp LIBS framescope_oracle opencv_videoio
  opencv_imgcodecs LABELS unit)
framescope_test(server_test SOURCES server_test.cpp LIBS framescope_oracle PkgConfig::HTTPLIB
  opencv_videoio opencv_imgcodecs LABELS unit)
framescope_test(hostile_clients_test SOURCES hostile_clients_test.cpp LIBS framescope_oracle
  PkgConfig::HTTPLIB OpenSSL::SSL opencv_videoio opencv_imgcodecs LABELS unit)
framescope_test(uplink_test SOURCES uplink_test.cpp LIBS framescope_oracle PkgConfig::HTTPLIB
  LABELS unit)
target_compile_definitions(server_test PRIVATE FRAMESCOPE_VERSION="${PROJECT_VERSION}")
framescope_test(tokens_test SOURCES tokens_test.cpp LIBS framescope_oracle LABELS unit)
framescope_test(triton_model_test SOURCES triton_model_test.cpp
  LIBS framescope_oracle opencv_videoio opencv_imgcodecs nlohmann_json::nlohmann_json LABELS unit)
target_compile_definitions(triton_model_test PRIVATE FRAMESCOPE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
