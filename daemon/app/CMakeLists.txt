# magcald by role (daemon/app/README.md "Files"):
# - magcal_daemon_core: the daemon's pure parts: configuration and its schema, the orbit and
#   housekeeping buffers, the sample loop and its estimators' state, the lifecycle, the logger.
#   No DDS, no devices, no threads, no clocks.
add_library(magcal_daemon_core STATIC
  config.cpp
  config_schema.cpp
  crc32.cpp
  orbit_buffer.cpp
  lifecycle.cpp
  log.cpp
  sample_loop.cpp
  shadow_estimators.cpp
  estimator_state.cpp)
target_include_directories(magcal_daemon_core PUBLIC ${PROJECT_SOURCE_DIR}/daemon)
target_link_libraries(magcal_daemon_core PUBLIC magcal_core magcal_calib magcal_field magcal_geo
                      magcal_policy magcal_rm3100 PRIVATE tomlplusplus::tomlplusplus)
magcal_warnings(magcal_daemon_core)

# - magcal_daemon_io: every boundary with the outside: the DDS adapter (the only user of the
#   IDL), the sample sources (RM3100 over spidev/gpiod or emulated, the paced simulation), the
#   state store and its I/O thread, sd_notify, signals, real-time scheduling, the clocks.
add_library(magcal_daemon_io STATIC
  dds_adapter.cpp
  dds_convert.cpp
  rm3100_source.cpp
  sim_source.cpp
  paced_sim_source.cpp
  file_system.cpp
  state_store.cpp
  state_writer.cpp
  health.cpp
  signals.cpp
  realtime.cpp
  clock_map.cpp)
target_link_libraries(magcal_daemon_io PUBLIC magcal_daemon_core magcal_sim magcal_dds
                      Threads::Threads PRIVATE PkgConfig::Systemd)
# Only the file that searches the data directories gets them (ccache hits across build trees).
set_property(SOURCE sim_source.cpp APPEND PROPERTY COMPILE_DEFINITIONS
  MAGCAL_SOURCE_DATA_DIR="${MAGCAL_SOURCE_DATA_DIR}"
  MAGCAL_INSTALL_DATA_DIR="${MAGCAL_INSTALL_DATA_DIR}")
magcal_warnings(magcal_daemon_io)

# - magcal_daemon_runtime: what runs them: the policy runner, the per-sample pipeline, the
#   controller, the run loop, the end-of-run reports, the set-up steps and the composition root.
add_library(magcal_daemon_runtime STATIC
  policy_runner.cpp
  store_mapping.cpp
  sample_pipeline.cpp
  controller.cpp
  run_loop.cpp
  run_report.cpp
  setup.cpp
  run_options.cpp
  app.cpp)
target_link_libraries(magcal_daemon_runtime PUBLIC magcal_daemon_io PRIVATE nlohmann_json::nlohmann_json)
magcal_warnings(magcal_daemon_runtime)

# magcald: its flags (main.cpp).
add_executable(magcald main.cpp)
target_link_libraries(magcald PRIVATE magcal_daemon_runtime magcal_version CLI11::CLI11)
magcal_warnings(magcald)
install(TARGETS magcald RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
