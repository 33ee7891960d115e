# lib/field unit tests: NOAA/IAGA test tables, validity, load errors, catalogue, importer,
# "no allocation" proof, and the `magcal field` CLI as a subprocess.
magcal_add_gtest(NAME field_reference_test SOURCES reference_field_test.cpp
                 LIBS magcal_field PkgConfig::GeographicLib LABELS unit)
magcal_add_gtest(NAME field_magnitude_test SOURCES magnitude_test.cpp
                 LIBS magcal_field magcal_geo LABELS unit)
magcal_add_gtest(NAME field_catalogue_test SOURCES model_catalogue_test.cpp
                 LIBS magcal_field LABELS unit)
# Its own binary: it replaces the global operator new to count allocations.
magcal_add_gtest(NAME field_alloc_test SOURCES no_allocation_test.cpp
                 LIBS magcal_field magcal_geo magcal_test_counting_allocator LABELS unit)
magcal_add_gtest(NAME field_import_test SOURCES coefficient_import_test.cpp
                 LIBS magcal_field LABELS unit)
if(TARGET magcal AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/field_cli_test.cpp)
  magcal_add_gtest(NAME field_cli_test SOURCES field_cli_test.cpp
                   LIBS magcal_field nlohmann_json::nlohmann_json LABELS unit)
  target_compile_definitions(field_cli_test PRIVATE MAGCAL_CLI="$<TARGET_FILE:magcal>")
  add_dependencies(field_cli_test magcal)
endif()
magcal_add_gtest(NAME field_one_pass_test SOURCES one_pass_sum_test.cpp
                 LIBS magcal_field magcal_geo PkgConfig::GeographicLib LABELS unit)
