pkg_check_modules(MICROHTTPD REQUIRED IMPORTED_TARGET libmicrohttpd)
pkg_check_modules(GNUTLS REQUIRED IMPORTED_TARGET gnutls)
pkg_check_modules(LIBCURL REQUIRED IMPORTED_TARGET libcurl)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(OpenSSL REQUIRED)
framescope_module(oracle SOURCES oip.cpp detector.cpp server.cpp client.cpp uplink.cpp
  tokens.cpp connection_deadlines.cpp breaker.cpp
  DEPS framescope_base framescope_store)
target_link_libraries(framescope_oracle PRIVATE nlohmann_json::nlohmann_json PkgConfig::MICROHTTPD
  PkgConfig::GNUTLS PkgConfig::LIBCURL OpenSSL::Crypto opencv_core opencv_imgcodecs opencv_dnn Threads::Threads)
