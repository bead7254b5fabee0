framescope_test(eval_cli_test SOURCES eval_cli_test.cpp LIBS framescope_config Eigen3::Eigen LABELS unit)
target_compile_definitions(eval_cli_test PRIVATE FRAMESCOPE_EVAL="$<TARGET_FILE:framescope-eval>")
add_dependencies(eval_cli_test framescope-eval)
