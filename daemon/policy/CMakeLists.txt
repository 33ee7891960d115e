# magcal_policy: the online-calibration operations logic: bounds, activation policy, rollback,
# the observability gate and its maths, operator commands, A/B comparison. Pure: no DDS, threads,
# clocks or I/O; the daemon (daemon/app) executes the persistence and publication it requests.
add_library(magcal_policy STATIC policy.cpp policy_commands.cpp observability.cpp set_quality.cpp)
target_include_directories(magcal_policy PUBLIC ${PROJECT_SOURCE_DIR}/daemon)
target_link_libraries(magcal_policy PUBLIC magcal_core magcal_calib)
magcal_warnings(magcal_policy)
