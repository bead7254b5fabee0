find_package(OpenSSL REQUIRED)
# The evaluation (docs/evaluation.md): scenario files and their conditions
# (scenario.cpp, transform.cpp, bdd100k.cpp), the prepared footage and its
# caches, one arm's replay through the daemon's own valuation, selection,
# trainer and validation (arm.cpp), results.csv and the report. The data it
# reads, shipped scenarios, experiments on their frames and footage, lives
# in scenario/; its command line in tools/eval/.
framescope_module(evaluation SOURCES transform.cpp scenario.cpp bdd100k.cpp footage.cpp
  progress.cpp frame_cache.cpp labeler.cpp local_oracle.cpp text_file.cpp prepared_scenario.cpp
  arm.cpp results.cpp evaluation_files.cpp result_index.cpp invariants.cpp paired_bootstrap.cpp
  pooled_draws.cpp report_plots.cpp report.cpp
  DEPS framescope_base framescope_config framescope_valuation framescope_hal framescope_learning
  framescope_oracle opencv_core)
target_link_libraries(framescope_evaluation PRIVATE opencv_imgproc opencv_imgcodecs
  PkgConfig::TOMLPP nlohmann_json::nlohmann_json OpenSSL::Crypto)
target_compile_definitions(framescope_evaluation PRIVATE
  FRAMESCOPE_DEFAULT_MODELS_DIR="${CMAKE_INSTALL_PREFIX}/share/framescope/models")
