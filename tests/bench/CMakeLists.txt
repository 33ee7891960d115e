magcal_add_subdirectories(field geo calib rm3100 dds daemon replay telemetry pipeline)
