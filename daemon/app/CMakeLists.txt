# magcal_daemon_core: the daemon parts that do not depend on the other modules (configuration,
# state store, health/sd_notify, orbit input buffer, signals, lifecycle). The magcald executable
# (composition root) links it together with the lib/, drivers/ and dds/ modules.
add_library(magcal_daemon_core STATIC
  config.cpp
  crc32.cpp
  file_system.cpp
  state_store.cpp
  health.cpp
  orbit_buffer.cpp
  signals.cpp
  lifecycle.cpp
  log.cpp
  realtime.cpp)
target_include_directories(magcal_daemon_core PUBLIC ${PROJECT_SOURCE_DIR}/daemon)
target_link_libraries(magcal_daemon_core PUBLIC magcal_core
                      PRIVATE tomlplusplus::tomlplusplus PkgConfig::Systemd)
magcal_warnings(magcal_daemon_core)

# magcald: the composition root. For now a skeleton (flags, config, logging, signals, state
# store, sd_notify); the sample source, field, estimators and DDS are wired in a later step.
add_executable(magcald main.cpp)
target_link_libraries(magcald PRIVATE magcal_daemon_core CLI11::CLI11)
magcal_warnings(magcald)
install(TARGETS magcald RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
