add_executable(framescope-bench ring_bench.cpp value_bench.cpp backbone_bench.cpp pipeline_bench.cpp
  trainer_bench.cpp)
target_link_libraries(framescope-bench PRIVATE framescope_ipc framescope_valuation framescope_hal
  framescope_pipeline
  framescope_alloc_counter benchmark::benchmark benchmark::benchmark_main Boost::headers framescope_warnings)
target_compile_definitions(framescope-bench PRIVATE FRAMESCOPE_MODELS_DIR="${FRAMESCOPE_MODELS_DIR}")
