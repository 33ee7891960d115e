# Integration checks of the daemon's systemd units (CI checks the installed unit).
# The units are the ones configured by systemd/install.cmake, i.e. with the real install paths;
# ExecStart's binary is swapped for an existing executable (magcald once it is built).
if(MAGCAL_UNIT_FILE)
find_program(MAGCAL_SYSTEMD_ANALYZE systemd-analyze)
if(TARGET magcald)
  set(_unit_exe $<TARGET_FILE:magcald>)
else()
  set(_unit_exe /bin/true)
endif()
set(_check ${CMAKE_CURRENT_SOURCE_DIR}/check_unit.sh)

add_test(NAME daemon_unit_verify
         COMMAND ${_check} verify ${MAGCAL_UNIT_FILE} ${MAGCAL_ROUDI_UNIT_FILE} -- ${_unit_exe})
add_test(NAME daemon_unit_security
         COMMAND ${_check} security ${MAGCAL_UNIT_FILE} 2.5 -- ${_unit_exe})

# The gate itself must fail on a bad unit: a typo that systemd-analyze only warns about
# (exit 0), and a unit with no hardening (exposure far above 2.5).
set(_bad ${CMAKE_CURRENT_BINARY_DIR}/bad)
file(MAKE_DIRECTORY ${_bad})
file(WRITE ${_bad}/magcald-typo.service
     "[Unit]\nDescription=typo\n[Service]\nType=notifyy\nExecStart=/bin/true\nWatchdogSec=2 parsecs\n")
file(WRITE ${_bad}/magcald-open.service
     "[Unit]\nDescription=no hardening\n[Service]\nType=notify\nExecStart=/bin/true\n")
add_test(NAME daemon_unit_verify_rejects_typos
         COMMAND ${_check} verify ${_bad}/magcald-typo.service -- /bin/true)
add_test(NAME daemon_unit_security_rejects_open_unit
         COMMAND ${_check} security ${_bad}/magcald-open.service 2.5 -- /bin/true)
set_tests_properties(daemon_unit_verify_rejects_typos daemon_unit_security_rejects_open_unit
                     PROPERTIES WILL_FAIL TRUE)
set_tests_properties(daemon_unit_verify daemon_unit_security daemon_unit_verify_rejects_typos
                     daemon_unit_security_rejects_open_unit
                     PROPERTIES LABELS integration TIMEOUT 60)
endif()

# A separate ADCS process for the hardware path (adcs/orbit + adcs/housekeeping over DDS);
# also used by tests/bench/daemon/bench-magcald.sh.
if(TARGET magcal_dds)
  add_executable(magcald_adcs_publisher adcs_publisher.cpp)
  target_link_libraries(magcald_adcs_publisher PRIVATE magcal_dds)
  magcal_warnings(magcald_adcs_publisher)
endif()

# magcald as a process (flags, exit codes, --dump-config, bad config, fake systemd + signals,
# the hardware path on the emulated chip beside the publisher above).
if(TARGET magcald AND TARGET magcald_adcs_publisher)
  magcal_add_gtest(NAME daemon_magcald_process_test SOURCES magcald_process_test.cpp
                   LIBS magcal_daemon_io LABELS integration TIMEOUT 90 RESOURCE_LOCK roudi)
  target_compile_definitions(daemon_magcald_process_test PRIVATE
                             MAGCALD_PATH="$<TARGET_FILE:magcald>"
                             MAGCALD_ADCS_PUBLISHER_PATH="$<TARGET_FILE:magcald_adcs_publisher>")
  add_dependencies(daemon_magcald_process_test magcald magcald_adcs_publisher)
endif()

# End to end: magcald beside a separate DDS subscriber (this test process); convergence,
# persistence, kill -9 + resume, orbit input stopping, unusable state directory.
if(TARGET magcald AND TARGET magcal_dds)
  magcal_add_gtest(NAME daemon_magcald_e2e_test SOURCES magcald_e2e_test.cpp
                   LIBS magcal_dds magcal_test_support LABELS integration TIMEOUT 120
                   RESOURCE_LOCK roudi)
  target_compile_definitions(daemon_magcald_e2e_test PRIVATE
                             MAGCALD_PATH="$<TARGET_FILE:magcald>")
  add_dependencies(daemon_magcald_e2e_test magcald)
endif()

# Honest uncertainty on every output: covariance on magcal/calibrated, σ/statistics/estimator
# on magcal/params (also through `magcal params --json`), --summary-json.
if(TARGET magcald AND TARGET magcal AND TARGET magcal_dds)
  magcal_add_gtest(NAME daemon_magcald_uncertainty_e2e_test
                   SOURCES magcald_uncertainty_e2e_test.cpp
                   LIBS magcal_dds nlohmann_json::nlohmann_json Eigen3::Eigen magcal_test_support
                   LABELS integration TIMEOUT 150 RESOURCE_LOCK roudi)
  target_compile_definitions(daemon_magcald_uncertainty_e2e_test PRIVATE
                             MAGCALD_PATH="$<TARGET_FILE:magcald>"
                             MAGCAL_CLI_PATH="$<TARGET_FILE:magcal>")
  add_dependencies(daemon_magcald_uncertainty_e2e_test magcald magcal)
endif()

# realtime.sched_fifo reaches Cyclone's threads (reads /proc/<pid>/task/*/stat of a running
# magcald; skips naming EPERM when the process may not use SCHED_FIFO).
if(TARGET magcald)
  magcal_add_gtest(NAME daemon_magcald_realtime_test SOURCES magcald_realtime_test.cpp
                   LABELS integration TIMEOUT 60 RESOURCE_LOCK roudi)
  target_compile_definitions(daemon_magcald_realtime_test PRIVATE
                             MAGCALD_PATH="$<TARGET_FILE:magcald>")
  add_dependencies(daemon_magcald_realtime_test magcald)
endif()

# kill -9 torture: random kills of magcald (manual mode, load + activate over loopback DDS);
# after each the state loads cleanly and the last acked activation is active
# (tools/bench/kill_torture.sh runs it with 1000 kills).
if(TARGET magcald AND TARGET magcal_dds)
  magcal_add_gtest(NAME daemon_magcald_faults_test SOURCES magcald_faults_test.cpp
                   LIBS magcal_daemon_io magcal_dds magcal_test_support LABELS integration
                   TIMEOUT 180
                   RESOURCE_LOCK roudi)
  target_compile_definitions(daemon_magcald_faults_test PRIVATE
                             MAGCALD_PATH="$<TARGET_FILE:magcald>")
  add_dependencies(daemon_magcald_faults_test magcald)
endif()

# The cold start end to end: magcald --sim boom-cold (no prior set) beside a DDS subscriber: a
# first set active within 2 orbits, the floor, QUALITY_UNCALIBRATED until then.
if(TARGET magcald AND TARGET magcal_dds)
  magcal_add_gtest(NAME daemon_magcald_coldstart_test SOURCES magcald_coldstart_test.cpp
                   LIBS magcal_dds magcal_test_support LABELS integration TIMEOUT 120
                   RESOURCE_LOCK roudi)
  target_compile_definitions(daemon_magcald_coldstart_test PRIVATE
                             MAGCALD_PATH="$<TARGET_FILE:magcald>")
  add_dependencies(daemon_magcald_coldstart_test magcald)
endif()

# Change detection at process level: step-change (EKF and the default estimators) and gain-step
# detected and re-learned; drift followed; no false alarms on 100 unchanged orbits (EKF and the
# default estimators), all at the simulator's fastest speed.
if(TARGET magcald)
  magcal_add_gtest(NAME daemon_magcald_change_test SOURCES magcald_change_test.cpp
                   LIBS magcal_calib LABELS integration TIMEOUT 300)
  target_compile_definitions(daemon_magcald_change_test PRIVATE
                             MAGCALD_PATH="$<TARGET_FILE:magcald>")
  add_dependencies(daemon_magcald_change_test magcald)
endif()
