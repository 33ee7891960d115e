# magcal_telemetry: streaming telemetry CSV reader and atomic writer (docs/design.md format).
# fast_float (Debian libfast-float-dev, header-only) parses the numbers; it is PUBLIC because
# number_parse.hpp, which the reader's test and bench include, includes it.
find_package(FastFloat CONFIG REQUIRED)
add_library(magcal_telemetry STATIC telemetry_csv.cpp csv_writer.cpp)
target_include_directories(magcal_telemetry PUBLIC ${PROJECT_SOURCE_DIR}/lib)
target_link_libraries(magcal_telemetry PUBLIC magcal_core FastFloat::fast_float)
magcal_warnings(magcal_telemetry)

# Install and export (cmake/MagcalInstall.cmake): magcal::telemetry, headers under include/magcal/telemetry.
magcal_install_library(magcal_telemetry telemetry)
