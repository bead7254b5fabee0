framescope_module(base SOURCES status.cpp unique_fd.cpp json_depth.cpp durable_file.cpp jpeg_size.cpp hex.cpp command_line.cpp version.cpp prometheus.cpp identity.cpp read_file.cpp human_format.cpp
  DEPS CLI11::CLI11)
target_compile_definitions(framescope_base PRIVATE FRAMESCOPE_VERSION="${PROJECT_VERSION}")
