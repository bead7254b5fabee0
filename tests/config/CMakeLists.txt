framescope_test(config_test SOURCES config_test.cpp choices_test.cpp toml_node_test.cpp LIBS framescope_config LABELS unit)
