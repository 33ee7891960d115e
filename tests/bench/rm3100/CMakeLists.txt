magcal_add_benchmark(NAME bench_rm3100 SOURCES bench_rm3100.cpp LIBS magcal_rm3100)
