add_executable(framescope-train main.cpp)
target_link_libraries(framescope-train PRIVATE framescope_learning framescope_valuation
  nlohmann_json::nlohmann_json opencv_imgcodecs framescope_warnings)
target_compile_definitions(framescope-train PRIVATE
  FRAMESCOPE_DEFAULT_MODELS_DIR="${CMAKE_INSTALL_PREFIX}/share/framescope/models")
install(TARGETS framescope-train RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
