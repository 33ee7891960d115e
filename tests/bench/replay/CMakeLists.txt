magcal_add_benchmark(NAME bench_telemetry SOURCES bench_telemetry.cpp
                     LIBS magcal_telemetry magcal_sim magcal_geo)
