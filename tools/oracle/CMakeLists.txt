add_executable(framescope-oracle main.cpp)
target_link_libraries(framescope-oracle PRIVATE framescope_oracle framescope_warnings)
target_compile_definitions(framescope-oracle PRIVATE
  FRAMESCOPE_DEFAULT_MODELS_DIR="${CMAKE_INSTALL_PREFIX}/share/framescope/models")
add_executable(framescope-oracle-load load.cpp)
target_link_libraries(framescope-oracle-load PRIVATE framescope_oracle opencv_videoio opencv_imgcodecs
  framescope_warnings)
install(TARGETS framescope-oracle RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
