# Journal logging: priority-prefixed lines on stderr, operator events with
# their MESSAGE_IDs (framescope/journal/log.h, message_ids.h).
add_library(framescope_journal log.cpp)
target_include_directories(framescope_journal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(framescope_journal PUBLIC framescope_config
  PRIVATE PkgConfig::LIBSYSTEMD framescope_warnings)
