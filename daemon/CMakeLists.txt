add_library(framescope_daemon pipeline.cpp counters.cpp log.cpp)
target_include_directories(framescope_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(framescope_daemon PUBLIC framescope_hal framescope_valuation framescope_store framescope_ipc
  framescope_config PRIVATE opencv_imgcodecs framescope_warnings)
add_executable(framescoped main.cpp)
target_link_libraries(framescoped PRIVATE framescope_daemon framescope_warnings)
target_compile_definitions(framescoped PRIVATE
  FRAMESCOPE_DEFAULT_MODELS_DIR="${CMAKE_INSTALL_PREFIX}/share/framescope/models")
