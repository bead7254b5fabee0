add_subdirectory(eval)
add_subdirectory(models)
add_subdirectory(oracle)
add_subdirectory(ctl)
