# DDS latency and 1 kHz throughput (tests/bench/dds/bench-dds.sh runs them beside ddsperf, with RouDi).
magcal_add_benchmark(NAME bench_dds SOURCES bench_dds.cpp LIBS magcal_dds)
