magcal_add_subdirectories(dds policy app)
