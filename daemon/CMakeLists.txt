magcal_add_subdirectories(dds app)
