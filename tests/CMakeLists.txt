# framescope_test(NAME SOURCES... LIBS... [LABELS ...])
# Labels: "unit" runs under AddressSanitizer + UBSan, "concurrency" under
# ThreadSanitizer (tools/dev test runs each label in its own build tree).
function(framescope_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main framescope_warnings)
  target_compile_definitions(${name} PRIVATE
    FRAMESCOPE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    FRAMESCOPE_MODELS_DIR="${FRAMESCOPE_MODELS_DIR}")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}" TIMEOUT 600)
endfunction()

add_subdirectory(ipc)
if(NOT FRAMESCOPE_CONCURRENCY_ONLY)
  add_subdirectory(base)
  add_subdirectory(config)
  add_subdirectory(hal)
  add_subdirectory(valuation)
  add_subdirectory(learning)
  add_subdirectory(scenario)
  add_subdirectory(store)
  add_subdirectory(oracle)
  add_subdirectory(daemon)
  add_subdirectory(models)
  add_subdirectory(tools)
  add_subdirectory(packaging)
endif()
