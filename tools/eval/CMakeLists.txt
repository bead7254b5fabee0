find_package(OpenSSL REQUIRED)
# Everything but main(), so tests/tools can test the parts (results.csv, the
# report's statistics) directly.
add_library(framescope_eval_core STATIC score_command.cpp profile_command.cpp bootstrap_command.cpp
  footage.cpp progress.cpp run_command.cpp merge_command.cpp frame_cache.cpp labeler.cpp
  local_oracle.cpp text_file.cpp prepared_scenario.cpp arm.cpp results.cpp evaluation_files.cpp
  result_index.cpp invariants.cpp paired_bootstrap.cpp report_plots.cpp report.cpp)
target_include_directories(framescope_eval_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(framescope_eval_core PUBLIC framescope_valuation framescope_hal framescope_config
  framescope_learning framescope_oracle framescope_scenario opencv_imgcodecs
  OpenSSL::Crypto PRIVATE framescope_warnings)
target_compile_definitions(framescope_eval_core PRIVATE
  FRAMESCOPE_DEFAULT_MODELS_DIR="${CMAKE_INSTALL_PREFIX}/share/framescope/models")
add_executable(framescope-eval main.cpp)
target_link_libraries(framescope-eval PRIVATE framescope_eval_core framescope_warnings)
install(TARGETS framescope-eval RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
