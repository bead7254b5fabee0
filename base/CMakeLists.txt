framescope_module(base SOURCES status.cpp unique_fd.cpp json_depth.cpp durable_file.cpp jpeg_size.cpp hex.cpp)
