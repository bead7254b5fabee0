find_package(OpenSSL REQUIRED)
add_executable(framescope-eval main.cpp score_command.cpp profile_command.cpp bootstrap_command.cpp footage.cpp
  progress.cpp run_command.cpp merge_command.cpp frame_cache.cpp labeler.cpp local_oracle.cpp
  prepared_scenario.cpp arm.cpp results.cpp evaluation_files.cpp report.cpp)
target_link_libraries(framescope-eval PRIVATE framescope_valuation framescope_hal framescope_config
  framescope_learning framescope_oracle framescope_scenario framescope_daemon opencv_imgcodecs
  OpenSSL::Crypto framescope_warnings)
target_compile_definitions(framescope-eval PRIVATE
  FRAMESCOPE_DEFAULT_MODELS_DIR="${CMAKE_INSTALL_PREFIX}/share/framescope/models")
install(TARGETS framescope-eval RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
