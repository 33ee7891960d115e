magcal_add_subdirectories(bus rm3100)
