pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
pkg_check_modules(LIBCURL REQUIRED IMPORTED_TARGET libcurl)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(OpenSSL REQUIRED)
framescope_module(oracle SOURCES oip.cpp detector.cpp server.cpp client.cpp uplink.cpp
  tokens.cpp
  DEPS framescope_base framescope_store)
target_link_libraries(framescope_oracle PRIVATE nlohmann_json::nlohmann_json PkgConfig::HTTPLIB
  PkgConfig::LIBCURL OpenSSL::Crypto opencv_core opencv_imgcodecs opencv_dnn Threads::Threads)
