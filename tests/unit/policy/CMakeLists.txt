# daemon/policy unit tests: bounds, manual/auto activation, rollback, observability gate,
# commands and idempotency, the A/B comparison against an offline recomputation.
magcal_add_gtest(NAME policy_test SOURCES policy_test.cpp LIBS magcal_policy magcal_calib
                 LABELS unit TIMEOUT 120)
# A ground set's declared model and hk channels against the daemon's (load, compare).
magcal_add_gtest(NAME policy_load_validation_test SOURCES policy_load_validation_test.cpp
                 LIBS magcal_policy magcal_calib LABELS unit)
# The counting operator new lives in its own executable.
magcal_add_gtest(NAME policy_no_alloc_test SOURCES no_alloc_test.cpp
                 LIBS magcal_policy magcal_calib magcal_test_counting_allocator LABELS unit)
# magcald's policy wiring (daemon/app/policy_runner.*, dds_convert.*): IDL conversions, commands
# with acks and
# the command history, persistence across a restart, bounds, status, compare result.
magcal_add_gtest(NAME policy_runner_test SOURCES policy_runner_test.cpp
                 LIBS magcal_daemon_runtime magcal_test_support LABELS unit)
magcal_add_gtest(NAME policy_runner_no_alloc_test SOURCES policy_runner_no_alloc_test.cpp
                 LIBS magcal_daemon_runtime magcal_test_counting_allocator LABELS unit)
# The daemon's cold start: first-set bounds, Policy::offerFirstSet, PolicyRunner's bootstrap
# window on a synthetic stream (uncalibrated flag, events, retries, restart).
magcal_add_gtest(NAME policy_cold_start_test SOURCES cold_start_test.cpp
                 LIBS magcal_daemon_runtime magcal_test_support LABELS unit TIMEOUT 120)
# A detected calibration change: what each mode does (Policy::onChangeDetected).
magcal_add_gtest(NAME policy_change_test SOURCES policy_change_test.cpp
                 LIBS magcal_policy magcal_calib LABELS unit)
