# framescope-eval: the evaluation's command line (run, merge, report, score,
# profile, bootstrap); the work is the evaluation library's (evaluation/).
add_executable(framescope-eval main.cpp score_command.cpp profile_command.cpp
  bootstrap_command.cpp run_command.cpp merge_command.cpp)
target_link_libraries(framescope-eval PRIVATE framescope_evaluation framescope_valuation
  framescope_hal framescope_config framescope_learning framescope_oracle opencv_imgcodecs
  framescope_warnings)
target_compile_definitions(framescope-eval PRIVATE
  FRAMESCOPE_DEFAULT_MODELS_DIR="${CMAKE_INSTALL_PREFIX}/share/framescope/models")
install(TARGETS framescope-eval RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
