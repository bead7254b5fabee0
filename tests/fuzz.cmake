# libFuzzer targets, built by clang in their own tree (tools/dev test):
#   ctest -L fuzz   runs each for FRAMESCOPE_FUZZ_SECONDS from its seed corpus; one
#                   allocation over 256 MB is a finding (a size taken on trust).
find_package(nlohmann_json 3.10 REQUIRED)
set(FRAMESCOPE_FUZZ_SECONDS 45 CACHE STRING "how long each fuzz target runs in ctest")

# framescope_fuzz(NAME SEEDS DIR SOURCES ... INCLUDES ...): one target and its
# ctest; new inputs go to a corpus in the build tree, the committed seeds stay.
function(framescope_fuzz name)
  cmake_parse_arguments(F "" "SEEDS" "SOURCES;INCLUDES" ${ARGN})
  add_executable(${name} ${F_SOURCES})
  target_include_directories(${name} PRIVATE ${F_INCLUDES})
  target_link_libraries(${name} PRIVATE framescope_base nlohmann_json::nlohmann_json framescope_warnings)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1
    sh -c "mkdir -p ${name}-corpus && exec $<TARGET_FILE:${name}> -max_total_time=${FRAMESCOPE_FUZZ_SECONDS} -seed=1 -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=256 -print_final_stats=1 ${name}-corpus ${F_SEEDS}")
  set_tests_properties(${name} PROPERTIES LABELS fuzz TIMEOUT 600)
endfunction()

framescope_fuzz(oip_fuzz SEEDS ${PROJECT_SOURCE_DIR}/tests/oracle/fuzz-corpus
  SOURCES ${PROJECT_SOURCE_DIR}/tests/oracle/oip_fuzz.cpp ${PROJECT_SOURCE_DIR}/oracle/oip.cpp
  INCLUDES ${PROJECT_SOURCE_DIR}/oracle/include)
framescope_fuzz(control_fuzz SEEDS ${PROJECT_SOURCE_DIR}/tests/ipc/fuzz-corpus
  SOURCES ${PROJECT_SOURCE_DIR}/tests/ipc/control_fuzz.cpp ${PROJECT_SOURCE_DIR}/ipc/control_protocol.cpp
  INCLUDES ${PROJECT_SOURCE_DIR}/ipc/include)
