# libFuzzer targets, built by clang in their own tree (tools/dev test):
#   ctest -L fuzz   runs each for FRAMESCOPE_FUZZ_SECONDS from its seed corpus.
find_package(nlohmann_json 3.10 REQUIRED)
set(FRAMESCOPE_FUZZ_SECONDS 45 CACHE STRING "how long each fuzz target runs in ctest")
add_executable(oip_fuzz ${PROJECT_SOURCE_DIR}/tests/oracle/oip_fuzz.cpp ${PROJECT_SOURCE_DIR}/oracle/oip.cpp)
target_include_directories(oip_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/oracle/include)
target_link_libraries(oip_fuzz PRIVATE framescope_base nlohmann_json::nlohmann_json framescope_warnings)
target_compile_options(oip_fuzz PRIVATE -fsanitize=fuzzer)
target_link_options(oip_fuzz PRIVATE -fsanitize=fuzzer)
# New inputs go to a corpus in the build tree; the committed seeds stay as they are.
add_test(NAME oip_fuzz COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1
  sh -c "mkdir -p corpus && exec $<TARGET_FILE:oip_fuzz> -max_total_time=${FRAMESCOPE_FUZZ_SECONDS} -seed=1 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 corpus ${PROJECT_SOURCE_DIR}/tests/oracle/fuzz-corpus")
set_tests_properties(oip_fuzz PROPERTIES LABELS fuzz TIMEOUT 600)

add_executable(control_fuzz ${PROJECT_SOURCE_DIR}/tests/ipc/control_fuzz.cpp
  ${PROJECT_SOURCE_DIR}/ipc/control_protocol.cpp)
target_include_directories(control_fuzz PRIVATE ${PROJECT_SOURCE_DIR}/ipc/include)
target_link_libraries(control_fuzz PRIVATE framescope_base nlohmann_json::nlohmann_json framescope_warnings)
target_compile_options(control_fuzz PRIVATE -fsanitize=fuzzer)
target_link_options(control_fuzz PRIVATE -fsanitize=fuzzer)
add_test(NAME control_fuzz COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1
  sh -c "mkdir -p control-corpus && exec $<TARGET_FILE:control_fuzz> -max_total_time=${FRAMESCOPE_FUZZ_SECONDS} -seed=1 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 control-corpus ${PROJECT_SOURCE_DIR}/tests/ipc/fuzz-corpus")
set_tests_properties(control_fuzz PROPERTIES LABELS fuzz TIMEOUT 600)
