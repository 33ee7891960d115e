# Unit tests of daemon/app (magcal_daemon_core, _io, _runtime).

# The counting allocator (magcal_test_counting_allocator) is in tests/support.

magcal_add_gtest(NAME daemon_config_test SOURCES config_test.cpp
                 LIBS magcal_daemon_core LABELS unit)
magcal_add_gtest(NAME daemon_config_input_test SOURCES config_input_test.cpp
                 LIBS magcal_daemon_core LABELS unit)
magcal_add_gtest(NAME daemon_log_hygiene_test SOURCES log_hygiene_test.cpp
                 LIBS magcal_daemon_core LABELS unit)
magcal_add_gtest(NAME daemon_state_store_test SOURCES state_store_test.cpp
                 LIBS magcal_daemon_io magcal_test_support LABELS unit)
magcal_add_gtest(NAME daemon_state_durability_test SOURCES state_durability_test.cpp
                 LIBS magcal_daemon_io magcal_test_support LABELS unit)
magcal_add_gtest(NAME daemon_health_test SOURCES health_test.cpp
                 LIBS magcal_daemon_io LABELS unit)
magcal_add_gtest(NAME daemon_orbit_buffer_test SOURCES orbit_buffer_test.cpp
                 LIBS magcal_daemon_core magcal_test_counting_allocator LABELS unit)
magcal_add_gtest(NAME daemon_signals_test SOURCES signals_test.cpp
                 LIBS magcal_daemon_io LABELS unit)
magcal_add_gtest(NAME daemon_spsc_queue_test SOURCES spsc_queue_test.cpp
                 LIBS magcal_daemon_core magcal_test_counting_allocator Threads::Threads
                 LABELS unit)
magcal_add_gtest(NAME daemon_realtime_test SOURCES realtime_test.cpp
                 LIBS magcal_daemon_io Threads::Threads LABELS unit)
magcal_add_gtest(NAME daemon_sample_loop_test SOURCES sample_loop_test.cpp
                 LIBS magcal_daemon_io magcal_test_counting_allocator LABELS unit)
magcal_add_gtest(NAME daemon_estimator_state_test SOURCES estimator_state_test.cpp
                 LIBS magcal_daemon_io magcal_test_counting_allocator LABELS unit)
magcal_add_gtest(NAME daemon_orbit_frames_test SOURCES orbit_frames_test.cpp
                 LIBS magcal_daemon_io LABELS unit)
# The hardware path's sensor source over the emulated chip in real time (no /dev needed).
magcal_add_gtest(NAME daemon_rm3100_source_test SOURCES rm3100_source_test.cpp
                 LIBS magcal_daemon_io magcal_test_counting_allocator LABELS unit TIMEOUT 60)
# Housekeeping regressors (+hk) in the online estimators, on the payload-heavy scenario.
magcal_add_gtest(NAME daemon_hk_regressors_test SOURCES hk_regressors_test.cpp
                 LIBS magcal_daemon_runtime magcal_test_counting_allocator
                 LABELS unit)
magcal_add_gtest(NAME daemon_wake_lead_test SOURCES wake_lead_test.cpp
                 LIBS magcal_daemon_core LABELS unit)
# The DDS adapter's conversions (daemon/app/dds_convert.*): status, calibrated, ADCS inputs.
magcal_add_gtest(NAME daemon_dds_convert_test SOURCES dds_convert_test.cpp
                 LIBS magcal_daemon_io LABELS unit)
# Uncertainty on the outputs: a learned set's σ/statistics/estimator on magcal/params, the
# per-sample covariance and flags on magcal/calibrated and the ROS MagneticField.
magcal_add_gtest(NAME daemon_uncertainty_outputs_test SOURCES uncertainty_outputs_test.cpp
                 LIBS magcal_daemon_io LABELS unit)
# Every allowed calibration.estimators value runs the estimator it names (schema walk).
magcal_add_gtest(NAME daemon_estimator_choice_test SOURCES estimator_choice_test.cpp
                 LIBS magcal_daemon_runtime magcal_test_counting_allocator LABELS unit)
