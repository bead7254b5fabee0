framescope_test(eval_cli_test SOURCES eval_cli_test.cpp
  LIBS framescope_config Eigen3::Eigen nlohmann_json::nlohmann_json LABELS unit)
target_compile_definitions(eval_cli_test PRIVATE FRAMESCOPE_EVAL="$<TARGET_FILE:framescope-eval>"
  FRAMESCOPE_TRAIN="$<TARGET_FILE:framescope-train>")
add_dependencies(eval_cli_test framescope-eval framescope-train)
framescope_test(train_cli_test SOURCES train_cli_test.cpp
  LIBS framescope_learning framescope_valuation framescope_oracle opencv_videoio opencv_imgcodecs
  LABELS unit)
target_compile_definitions(train_cli_test PRIVATE FRAMESCOPE_TRAIN="$<TARGET_FILE:framescope-train>")
add_dependencies(train_cli_test framescope-train)
framescope_test(eval_run_test SOURCES eval_run_test.cpp
  LIBS framescope_evaluation framescope_oracle opencv_videoio opencv_imgcodecs opencv_imgproc
  nlohmann_json::nlohmann_json LABELS unit)
target_compile_definitions(eval_run_test PRIVATE FRAMESCOPE_EVAL="$<TARGET_FILE:framescope-eval>")
add_dependencies(eval_run_test framescope-eval framescope-oracle)
# Two ctest entries from one binary, so ctest -j runs them side by side:
# the short scenario (and the CLI's errors), and the BDD100K protocol. Each
# labels a few hundred frames with the real detector: more than the default
# ten minutes under the sanitizers on a busy 2-core machine.
set_tests_properties(eval_run_test PROPERTIES TIMEOUT 1500)
set_property(TEST eval_run_test APPEND PROPERTY ENVIRONMENT "GTEST_FILTER=EvalRun.*:EvalRunErrors.*")
add_test(NAME eval_run_bdd100k_test COMMAND eval_run_test)
set_tests_properties(eval_run_bdd100k_test PROPERTIES LABELS unit TIMEOUT 1500
  ENVIRONMENT "GTEST_FILTER=EvalRunBdd100k.*")
framescope_test_tmpdir(eval_run_bdd100k_test)
# framescope-train runs at nice 19 (it lowers its own priority): on a busy
# machine (tools/dev load-test) it waits for every other test, and its
# 300-step run took more than the default 600 s. A hang guard, not a budget.
set_tests_properties(train_cli_test eval_cli_test PROPERTIES TIMEOUT 1800)
# As learning_e2e_test: alone, so the nice-19 trainer is not starved by the
# tests beside it.
set_tests_properties(train_cli_test eval_cli_test PROPERTIES RUN_SERIAL TRUE)
framescope_test(command_line_test SOURCES command_line_test.cpp LABELS unit)
target_compile_definitions(command_line_test PRIVATE FRAMESCOPE_VERSION="${PROJECT_VERSION}"
  FRAMESCOPED="$<TARGET_FILE:framescoped>" FRAMESCOPECTL="$<TARGET_FILE:framescopectl>"
  FRAMESCOPE_EVAL="$<TARGET_FILE:framescope-eval>" FRAMESCOPE_TRAIN="$<TARGET_FILE:framescope-train>"
  FRAMESCOPE_ORACLE="$<TARGET_FILE:framescope-oracle>"
  FRAMESCOPE_ORACLE_LOAD="$<TARGET_FILE:framescope-oracle-load>")
add_dependencies(command_line_test framescoped framescopectl framescope-eval framescope-train
  framescope-oracle framescope-oracle-load)
framescope_test(gallery_test SOURCES gallery_test.cpp
  LIBS framescope_store opencv_videoio opencv_imgcodecs LABELS unit)
target_compile_definitions(gallery_test PRIVATE FRAMESCOPECTL="$<TARGET_FILE:framescopectl>"
  GALLERY_SCREENSHOT="${CMAKE_BINARY_DIR}/test-artefacts/gallery.png")
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/test-artefacts)
add_dependencies(gallery_test framescopectl)
