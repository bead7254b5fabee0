find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_library(framescope_daemon pipeline.cpp capture_thread.cpp valuation_thread.cpp spool_thread.cpp
  counters.cpp log.cpp systemd_notify.cpp control_server.cpp
  service.cpp metrics.cpp trainer_process.cpp
  learner.cpp retention.cpp model_pruning.cpp deployment_check.cpp reload_plan.cpp
  detector_model.cpp fleet_identity.cpp)
# daemon/ wires the other modules into framescoped; its headers are not an
# API. Only its own tests (tests/daemon/) and the pipeline benchmark, which
# measures these threads themselves, see them, through framescope_daemon_internals.
target_include_directories(framescope_daemon PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_library(framescope_daemon_internals INTERFACE)
target_include_directories(framescope_daemon_internals INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(framescope_daemon_internals INTERFACE framescope_daemon)
target_link_libraries(framescope_daemon PUBLIC framescope_hal framescope_valuation framescope_store framescope_ipc
  framescope_oracle framescope_learning
  framescope_config PRIVATE opencv_imgcodecs PkgConfig::LIBSYSTEMD framescope_warnings)
add_executable(framescoped main.cpp)
target_link_libraries(framescoped PRIVATE framescope_daemon framescope_oracle framescope_warnings)
target_compile_definitions(framescoped PRIVATE
  FRAMESCOPE_DEFAULT_MODELS_DIR="${CMAKE_INSTALL_PREFIX}/share/framescope/models")
install(TARGETS framescoped RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
