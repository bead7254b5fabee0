find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
add_library(framescope_daemon pipeline.cpp counters.cpp log.cpp systemd_notify.cpp control_server.cpp
  service.cpp metrics.cpp idle_monitor.cpp trainer_process.cpp training_set.cpp
  learner.cpp retention.cpp model_pruning.cpp deployment_check.cpp
  detector_model.cpp fleet_identity.cpp)
target_include_directories(framescope_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(framescope_daemon PUBLIC framescope_hal framescope_valuation framescope_store framescope_ipc
  framescope_oracle framescope_learning
  framescope_config PRIVATE opencv_imgcodecs PkgConfig::LIBSYSTEMD framescope_warnings)
add_executable(framescoped main.cpp)
target_link_libraries(framescoped PRIVATE framescope_daemon framescope_oracle framescope_warnings)
target_compile_definitions(framescoped PRIVATE
  FRAMESCOPE_DEFAULT_MODELS_DIR="${CMAKE_INSTALL_PREFIX}/share/framescope/models")
install(TARGETS framescoped RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
