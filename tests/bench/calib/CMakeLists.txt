# bench_calib: Google Benchmark (run by tools/bench.sh calib).
magcal_add_benchmark(NAME bench_calib SOURCES bench_calib.cpp LIBS magcal_calib)
# The accuracy table (RMS error / CRLB): a plain program, not a timing, so it is kept out of
# the bench/ output directory that tools/bench.sh runs. See lib/calib/README.md for the command.
add_executable(calib_accuracy_table accuracy_table.cpp)
target_link_libraries(calib_accuracy_table PRIVATE magcal_calib)
magcal_warnings(calib_accuracy_table)
