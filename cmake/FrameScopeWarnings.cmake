# Warnings as errors for the project's own code; dependencies are SYSTEM includes.
add_library(framescope_warnings INTERFACE)
target_compile_options(framescope_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wcast-align -Wunused
  -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion -Wformat=2 -Werror)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports -Wrestrict and -Wstringop-overflow inside libstdc++'s own
  # std::string code at -O2/-O3 (GCC bugs 105329, 105651); they are off there.
  target_compile_options(framescope_warnings INTERFACE -Wno-restrict -Wno-stringop-overflow)
endif()

# -g1: line tables and function names, what a sanitizer's stack trace
# prints; without local variables' descriptions the ASan tree's objects
# take about a third of the disk and compile faster (docs/testing.md). -g gives
# gdb the locals. Added after CMAKE_CXX_FLAGS_RELWITHDEBINFO's -g, so it wins.
set(FRAMESCOPE_SANITIZE_DEBUG_INFO "-g1" CACHE STRING "debug information in a sanitizer tree")
# -O1, the level the sanitizers' own documentation asks for: ASan and UBSan
# instrument every inlined copy, and at -O2 the ASan tree's compiles take
# about 45% longer (retention.cpp: 15.7 s against 10.8 s) for tests that run
# no faster (framescope-train's tests: 83 s at -O2, 77-84 s at -O1; the CNN
# runs in OpenCV, which is not instrumented). docs/testing.md has the figures.
# Added after CMAKE_CXX_FLAGS_RELWITHDEBINFO's -O2, so it wins.
set(FRAMESCOPE_SANITIZE_OPTIMIZE "-O1" CACHE STRING "optimisation level of a sanitizer tree")
if(FRAMESCOPE_SANITIZE)
  add_compile_options(-fsanitize=${FRAMESCOPE_SANITIZE} -fno-omit-frame-pointer
    ${FRAMESCOPE_SANITIZE_DEBUG_INFO} ${FRAMESCOPE_SANITIZE_OPTIMIZE})
  add_link_options(-fsanitize=${FRAMESCOPE_SANITIZE})
  if(FRAMESCOPE_SANITIZE MATCHES "undefined")
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
endif()

# framescope_module(NAME SOURCES... [DEPS ...]): one library per top-level folder,
# public headers in <folder>/include/framescope/<folder>/.
function(framescope_module name)
  cmake_parse_arguments(M "" "" "SOURCES;DEPS" ${ARGN})
  add_library(framescope_${name} ${M_SOURCES})
  target_include_directories(framescope_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(framescope_${name} PUBLIC ${M_DEPS} PRIVATE framescope_warnings)
endfunction()
