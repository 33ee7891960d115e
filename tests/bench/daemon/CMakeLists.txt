magcal_add_benchmark(NAME bench_daemon SOURCES bench_daemon.cpp LIBS magcal_daemon_io)
# The checkpoint cost to the calling thread, inline vs hand-over to the state store's I/O thread
# (daemon/app/README.md "State files").
magcal_add_benchmark(NAME bench_state_store SOURCES bench_state_store.cpp LIBS magcal_daemon_io)

# The separate subscriber process of bench-magcald.sh's latency run (not a Google Benchmark:
# it measures another process).
if(MAGCAL_BUILD_BENCHMARKS)
  add_executable(magcald_latency_subscriber latency_subscriber.cpp)
  target_link_libraries(magcald_latency_subscriber PRIVATE magcal_dds)
  set_target_properties(magcald_latency_subscriber PROPERTIES
                        RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  magcal_warnings(magcald_latency_subscriber)
endif()

# The platform's timed wake-up floor (bench-magcald.sh prints it beside each latency run).
if(MAGCAL_BUILD_BENCHMARKS)
  add_executable(magcald_wake_floor wake_floor.cpp)
  set_target_properties(magcald_wake_floor PROPERTIES
                        RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  magcal_warnings(magcald_wake_floor)
endif()
