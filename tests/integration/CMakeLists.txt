magcal_add_subdirectories(dds daemon replay tools policy)
