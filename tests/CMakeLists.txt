# TEST_TMPDIR (gtest's ::testing::TempDir()) for test `name`: a folder of
# its own in this build tree. Tests name files under TempDir(); with /tmp
# for all, two trees testing at once on one machine (a load test beside CI)
# overwrote each other's evaluation caches and failed. Appended, so a later
# ENVIRONMENT must be appended too (set_property ... APPEND).
function(framescope_test_tmpdir name)
  string(REPLACE "/" "_" folder "${name}")
  set(dir "${CMAKE_BINARY_DIR}/test-tmp/${folder}")
  file(MAKE_DIRECTORY "${dir}")
  set_property(TEST ${name} APPEND PROPERTY ENVIRONMENT "TEST_TMPDIR=${dir}")
endfunction()

# framescope_test(NAME SOURCES... LIBS... [LABELS ...] [TIMEOUT S] [SHARDS N])
# Labels: "unit" runs under AddressSanitizer + UBSan, "concurrency" under
# ThreadSanitizer (tools/dev test runs each label in its own build tree).
# TIMEOUT (default 600 s) is a hang guard, not a speed check: every wait
# inside a test has its own bound. SHARDS N > 1 registers the binary as N
# ctest tests NAME/1of N ... (googletest's GTEST_SHARD_INDEX), so ctest -j
# spreads a long binary over the cores and each shard gets its own guard.
function(framescope_test name)
  cmake_parse_arguments(T "" "TIMEOUT;SHARDS" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main framescope_warnings)
  target_compile_definitions(${name} PRIVATE
    FRAMESCOPE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    FRAMESCOPE_MODELS_DIR="${FRAMESCOPE_MODELS_DIR}")
  if(T_SHARDS AND T_SHARDS GREATER 1)
    math(EXPR last "${T_SHARDS} - 1")
    foreach(i RANGE ${last})
      math(EXPR n "${i} + 1")
      add_test(NAME ${name}/${n}of${T_SHARDS} COMMAND ${name})
      set_tests_properties(${name}/${n}of${T_SHARDS} PROPERTIES LABELS "${T_LABELS}"
        TIMEOUT ${T_TIMEOUT} ENVIRONMENT "GTEST_TOTAL_SHARDS=${T_SHARDS};GTEST_SHARD_INDEX=${i}")
      framescope_test_tmpdir(${name}/${n}of${T_SHARDS})
    endforeach()
  else()
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}" TIMEOUT ${T_TIMEOUT})
    framescope_test_tmpdir(${name})
  endif()
endfunction()

add_subdirectory(ipc)
if(NOT FRAMESCOPE_CONCURRENCY_ONLY)
  add_subdirectory(base)
  add_subdirectory(config)
  add_subdirectory(hal)
  add_subdirectory(valuation)
  add_subdirectory(learning)
  add_subdirectory(evaluation)
  add_subdirectory(store)
  add_subdirectory(oracle)
  add_subdirectory(pipeline)
  add_subdirectory(daemon)
  add_subdirectory(models)
  add_subdirectory(tools)
  add_subdirectory(packaging)
endif()
