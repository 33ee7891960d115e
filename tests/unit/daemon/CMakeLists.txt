# Unit tests of daemon/app (magcal_daemon_core).

# Counting allocator: replaces global operator new/delete in the test executable that links it,
# so a test can prove a code path allocates nothing. Reusable by later sample-loop tests:
#   magcal_add_gtest(NAME ... LIBS magcal_test_counting_allocator ...)
add_library(magcal_test_counting_allocator OBJECT counting_allocator.cpp)
target_include_directories(magcal_test_counting_allocator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
magcal_warnings(magcal_test_counting_allocator)

magcal_add_gtest(NAME daemon_config_test SOURCES config_test.cpp
                 LIBS magcal_daemon_core LABELS unit)
magcal_add_gtest(NAME daemon_state_store_test SOURCES state_store_test.cpp
                 LIBS magcal_daemon_core LABELS unit)
magcal_add_gtest(NAME daemon_health_test SOURCES health_test.cpp
                 LIBS magcal_daemon_core LABELS unit)
magcal_add_gtest(NAME daemon_orbit_buffer_test SOURCES orbit_buffer_test.cpp
                 LIBS magcal_daemon_core magcal_test_counting_allocator LABELS unit)
magcal_add_gtest(NAME daemon_signals_test SOURCES signals_test.cpp
                 LIBS magcal_daemon_core LABELS unit)
magcal_add_gtest(NAME daemon_spsc_queue_test SOURCES spsc_queue_test.cpp
                 LIBS magcal_daemon_core magcal_test_counting_allocator Threads::Threads
                 LABELS unit)
magcal_add_gtest(NAME daemon_realtime_test SOURCES realtime_test.cpp
                 LIBS magcal_daemon_core Threads::Threads LABELS unit)
magcal_add_gtest(NAME daemon_sample_loop_test SOURCES sample_loop_test.cpp
                 LIBS magcal_daemon_loop magcal_test_counting_allocator LABELS unit)
magcal_add_gtest(NAME daemon_estimator_state_test SOURCES estimator_state_test.cpp
                 LIBS magcal_daemon_loop magcal_test_counting_allocator LABELS unit)
magcal_add_gtest(NAME daemon_orbit_frames_test SOURCES orbit_frames_test.cpp
                 LIBS magcal_daemon_loop LABELS unit)
