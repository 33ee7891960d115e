# magcal_daemon_core: the daemon parts that do not depend on the other modules (configuration,
# state store and its I/O thread, health/sd_notify, orbit input buffer, signals, lifecycle).
add_library(magcal_daemon_core STATIC
  config.cpp
  crc32.cpp
  file_system.cpp
  state_store.cpp
  state_writer.cpp
  health.cpp
  orbit_buffer.cpp
  signals.cpp
  lifecycle.cpp
  log.cpp
  realtime.cpp
  clock_map.cpp)
target_include_directories(magcal_daemon_core PUBLIC ${PROJECT_SOURCE_DIR}/daemon)
target_link_libraries(magcal_daemon_core PUBLIC magcal_core Threads::Threads
                      PRIVATE tomlplusplus::tomlplusplus PkgConfig::Systemd)
magcal_warnings(magcal_daemon_core)
# The checkpoint cost to the calling thread, inline vs hand-over to the state store's I/O thread
# (daemon/app/README.md "State files").
magcal_add_benchmark(NAME bench_state_store SOURCES state_store_bench.cpp LIBS magcal_daemon_core)

# magcal_daemon_loop: the sample loop (hot path) and the emulator+simulator sample source.
add_library(magcal_daemon_loop STATIC sample_loop.cpp sim_source.cpp shadow_estimators.cpp
            estimator_state.cpp rm3100_source.cpp)
target_link_libraries(magcal_daemon_loop PUBLIC magcal_daemon_core magcal_calib magcal_field
                      magcal_geo magcal_sim magcal_rm3100)
target_compile_definitions(magcal_daemon_loop PRIVATE
  MAGCAL_SOURCE_DATA_DIR="${MAGCAL_SOURCE_DATA_DIR}"
  MAGCAL_INSTALL_DATA_DIR="${MAGCAL_INSTALL_DATA_DIR}")
magcal_warnings(magcal_daemon_loop)

# magcal_daemon_policy: the policy (issue 8) wired to the daemon: PolicyRunner (per sample,
# commands, events -> state store and publishers, status) and CommandService (its DDS entities);
# SamplePipeline: the daemon side of one sample, shared by the simulation and hardware paths.
add_library(magcal_daemon_policy STATIC policy_runner.cpp command_service.cpp
            sample_pipeline.cpp)
target_link_libraries(magcal_daemon_policy PUBLIC magcal_daemon_loop magcal_policy magcal_dds)
magcal_warnings(magcal_daemon_policy)

# magcald: the composition root (app.cpp) and its flags (main.cpp).
add_executable(magcald main.cpp app.cpp)
target_link_libraries(magcald PRIVATE magcal_daemon_loop magcal_daemon_policy magcal_dds
                      CLI11::CLI11)
magcal_warnings(magcald)
install(TARGETS magcald RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
