# magcal_telemetry: streaming telemetry CSV reader and atomic writer (design.md format).
add_library(magcal_telemetry STATIC telemetry_csv.cpp)
target_include_directories(magcal_telemetry PUBLIC ${PROJECT_SOURCE_DIR}/lib)
target_link_libraries(magcal_telemetry PUBLIC magcal_core)
magcal_warnings(magcal_telemetry)

# Install and export (cmake/MagcalInstall.cmake): magcal::telemetry, headers under include/magcal/telemetry.
magcal_install_library(magcal_telemetry telemetry)
