magcal_add_subdirectories(core geo field calib sim telemetry bus rm3100 dds daemon policy replay tools)
