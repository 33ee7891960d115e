# magcal_field: the reference field (GeographicLib MagneticModel wrapper, catalogue and choice by
# date, data search path, reference-error model, NOAA .COF / IAGA .SHC importer). Pure: the only
# I/O is reading model files.
add_library(magcal_field STATIC
  reference_field.cpp
  one_pass_sum.cpp
  reference_error.cpp
  model_catalogue.cpp
  coefficient_import.cpp)
target_include_directories(magcal_field PUBLIC ${PROJECT_SOURCE_DIR}/lib)
target_link_libraries(magcal_field PUBLIC magcal_core magcal_geo Eigen3::Eigen
                      PRIVATE PkgConfig::GeographicLib)
# The compiled-in data directories (model_catalogue.hpp, "Search order"); the source tree's is
# searched only by programs whose executable lies under MAGCAL_FIELD_BINARY_DIR. Only the one
# file that uses them gets them, so the other files compile identically in every build tree (and
# ccache serves a package build or another checkout from the dev build's objects).
set_property(SOURCE model_catalogue.cpp APPEND PROPERTY COMPILE_DEFINITIONS
  MAGCAL_FIELD_SOURCE_DATA_DIR="${MAGCAL_SOURCE_DATA_DIR}"
  MAGCAL_FIELD_INSTALL_DATA_DIR="${MAGCAL_INSTALL_DATA_DIR}"
  MAGCAL_FIELD_BINARY_DIR="${PROJECT_BINARY_DIR}")
magcal_warnings(magcal_field)

# Install and export (cmake/MagcalInstall.cmake): magcal::field, headers under include/magcal/field.
magcal_install_library(magcal_field field)
