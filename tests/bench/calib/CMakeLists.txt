# bench_calib: Google Benchmark (run by tools/bench.sh calib).
magcal_add_benchmark(NAME bench_calib SOURCES bench_calib.cpp LIBS magcal_calib)
# The accuracy table (RMS error / CRLB): a plain program, not a timing, so it is kept out of
# the bench/ output directory that tools/bench.sh runs. See lib/calib/README.md for the command.
add_executable(calib_accuracy_table accuracy_table.cpp)
target_link_libraries(calib_accuracy_table PRIVATE magcal_calib)
magcal_warnings(calib_accuracy_table)
# RLS σ as magcald computes it (newest 8192 samples) on the correlated-error Monte-Carlo: a
# plain measuring program (lib/calib/README.md "Uncertainty"), not a test.
if(TARGET magcal_sim AND TARGET magcal_field)
  add_executable(calib_rls_nees rls_nees.cpp)
  target_link_libraries(calib_rls_nees PRIVATE magcal_calib magcal_sim magcal_field magcal_geo
                                               magcal_test_support)
  target_compile_definitions(calib_rls_nees PRIVATE MAGCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  magcal_warnings(calib_rls_nees)
endif()
