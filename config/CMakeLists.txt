framescope_module(config SOURCES choices.cpp schema.cpp load.cpp toml_node.cpp format.cpp suggest.cpp diff.cpp time_window.cpp byte_size.cpp DEPS framescope_base)
target_link_libraries(framescope_config PUBLIC PkgConfig::TOMLPP)
