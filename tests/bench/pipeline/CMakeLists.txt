# bench_pipeline: `magcal replay` throughput on a 1M-sample simulated file vs bare WMM rate.
magcal_add_benchmark(NAME bench_pipeline SOURCES bench_pipeline.cpp
  LIBS magcal_replay magcal_sim magcal_telemetry magcal_field magcal_geo PkgConfig::GeographicLib)
