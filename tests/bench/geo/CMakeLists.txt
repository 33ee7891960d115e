# bench_geo: frame transforms (exact eraC2t06a vs cached), geodetic conversion, time scales, and
# a bare GeographicLib WMM2025 evaluation as the baseline they are compared with.
magcal_add_benchmark(NAME bench_geo SOURCES bench_geo.cpp LIBS magcal_geo PkgConfig::GeographicLib PkgConfig::Erfa)
