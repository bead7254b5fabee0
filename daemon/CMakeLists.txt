add_library(framescope_daemon systemd_notify.cpp control_server.cpp service.cpp metrics.cpp
  trainer_process.cpp learner.cpp learner_retrain.cpp learner_versions.cpp model_pruning.cpp deployment_check.cpp reload_plan.cpp
  fleet_identity.cpp)
# daemon/ wires the other modules into framescoped; its headers are not an
# API. Only its own tests (tests/daemon/) see them, through
# framescope_daemon_internals.
target_include_directories(framescope_daemon PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_library(framescope_daemon_internals INTERFACE)
target_include_directories(framescope_daemon_internals INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(framescope_daemon_internals INTERFACE framescope_daemon)
target_link_libraries(framescope_daemon PUBLIC framescope_pipeline framescope_journal framescope_store
  framescope_oracle framescope_learning framescope_config
  PRIVATE opencv_imgcodecs PkgConfig::LIBSYSTEMD framescope_warnings)
add_executable(framescoped main.cpp)
target_link_libraries(framescoped PRIVATE framescope_daemon framescope_oracle framescope_warnings)
target_compile_definitions(framescoped PRIVATE
  FRAMESCOPE_DEFAULT_MODELS_DIR="${CMAKE_INSTALL_PREFIX}/share/framescope/models")
install(TARGETS framescoped RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
