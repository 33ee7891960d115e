# bench_field: one WMM evaluation, bare GeographicLib against the ReferenceField wrapper, and the
# whole GCRS position -> |B_ref| step. Run with `tools/bench.sh field`.
magcal_add_benchmark(NAME bench_field SOURCES bench_field.cpp
                     LIBS magcal_field magcal_geo PkgConfig::GeographicLib)
