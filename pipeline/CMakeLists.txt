# The frame path: camera to durable spool (framescope/pipeline/pipeline.h).
# Its three stages (capture, valuation, spool), one thread each, and what
# the spool keeps (retention); the daemon wires it to the uplink and the
# learner, the pipeline benchmark measures it alone.
add_library(framescope_pipeline pipeline.cpp stage_links.cpp capture_stage.cpp valuation_stage.cpp
  spool_stage.cpp counters.cpp detector_model.cpp retention.cpp kernel_statistics.cpp)
target_include_directories(framescope_pipeline PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(framescope_pipeline PUBLIC framescope_hal framescope_valuation framescope_store
  framescope_ipc framescope_learning framescope_config
  nlohmann_json::nlohmann_json PRIVATE framescope_journal framescope_warnings)
