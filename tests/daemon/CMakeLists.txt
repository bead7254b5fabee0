# Twelve runs of the whole daemon on real footage: about 1400 s on a busy
# 2-core machine (tools/dev load-test), so three shards, each guarded alone.
framescope_test(daemon_test SOURCES daemon_test.cpp LIBS framescope_store opencv_imgcodecs opencv_videoio
  LABELS unit TIMEOUT 1800 SHARDS 3)
target_compile_definitions(daemon_test PRIVATE FRAMESCOPED="$<TARGET_FILE:framescoped>"
  FRAMESCOPE_EVAL="$<TARGET_FILE:framescope-eval>")
add_dependencies(daemon_test framescoped framescope-eval)
framescope_test(oracle_e2e_test SOURCES oracle_e2e_test.cpp
  LIBS framescope_oracle framescope_store opencv_videoio opencv_imgcodecs LABELS unit)
target_compile_definitions(oracle_e2e_test PRIVATE FRAMESCOPED="$<TARGET_FILE:framescoped>"
  FRAMESCOPE_ORACLE="$<TARGET_FILE:framescope-oracle>")
add_dependencies(oracle_e2e_test framescoped framescope-oracle)
framescope_test(service_test SOURCES service_test.cpp LIBS framescope_ipc framescope_store LABELS unit)
target_compile_definitions(service_test PRIVATE FRAMESCOPED="$<TARGET_FILE:framescoped>"
  FRAMESCOPECTL="$<TARGET_FILE:framescopectl>")
add_dependencies(service_test framescoped framescopectl)
framescope_test(reload_plan_test SOURCES reload_plan_test.cpp LIBS framescope_daemon_internals LABELS unit)
framescope_test(trainer_process_test SOURCES trainer_process_test.cpp LIBS framescope_daemon_internals
  LABELS unit)
framescope_test(deployment_check_test SOURCES deployment_check_test.cpp LIBS framescope_daemon_internals
  LABELS unit)
target_compile_definitions(deployment_check_test PRIVATE FRAMESCOPED="$<TARGET_FILE:framescoped>")
add_dependencies(deployment_check_test framescoped)
framescope_test(fleet_identity_test SOURCES fleet_identity_test.cpp LIBS framescope_daemon_internals
  LABELS unit)
target_compile_definitions(fleet_identity_test PRIVATE FRAMESCOPE_VERSION="${PROJECT_VERSION}")
framescope_test(model_pruning_test SOURCES model_pruning_test.cpp
  LIBS framescope_daemon_internals framescope_store LABELS unit)
# The learning loop end to end (learning_loop.h): on a fixed camera, and on
# a moving one from the pretrained CenterNet head.
foreach(test learning_e2e_test learning_dashcam_e2e_test spool_lifecycle_e2e_test)
  framescope_test(${test} SOURCES ${test}.cpp
    LIBS framescope_evaluation framescope_store opencv_videoio opencv_imgcodecs
      nlohmann_json::nlohmann_json
    LABELS unit)
  target_compile_definitions(${test} PRIVATE FRAMESCOPED="$<TARGET_FILE:framescoped>"
    FRAMESCOPE_ORACLE="$<TARGET_FILE:framescope-oracle>"
    FRAMESCOPE_TRAIN="$<TARGET_FILE:framescope-train>" FRAMESCOPECTL="$<TARGET_FILE:framescopectl>")
  add_dependencies(${test} framescoped framescope-oracle framescope-train framescopectl)
endforeach()
framescope_test(learner_test SOURCES learner_test.cpp
  LIBS framescope_daemon_internals framescope_store opencv_videoio opencv_imgcodecs LABELS unit)
# The tests that run the whole daemon on real footage through the CNN: on a
# busy 2-core machine (tools/dev load-test) they take over the default
# 600 s. The bound is a hang guard; each wait inside has its own.
set_tests_properties(oracle_e2e_test service_test learning_e2e_test
  learning_dashcam_e2e_test learner_test PROPERTIES TIMEOUT 1800)
# Twenty quota-fills through the oracle's CNN under ASan: 439 s beside
# stress-ng alone, 1315 s with a soak and builds beside it as well
# (2026-12-22); its own wait is bounded at 2400 s.
set_tests_properties(spool_lifecycle_e2e_test PROPERTIES TIMEOUT 2700)
# It waits on framescope-train at nice 19, which yields to every other test
# ctest runs beside it: alone, a busy machine still gives the trainer the
# share of the CPU the tests do not use.
set_tests_properties(learning_e2e_test learning_dashcam_e2e_test spool_lifecycle_e2e_test
  PROPERTIES RUN_SERIAL TRUE)
