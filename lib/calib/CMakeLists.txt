# magcal_calib: calibration models, estimators, screening, metrics, observability. Pure.
file(GLOB MAGCAL_CALIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(magcal_calib STATIC ${MAGCAL_CALIB_SOURCES})
target_link_libraries(magcal_calib PUBLIC magcal_core Eigen3::Eigen)
magcal_warnings(magcal_calib)

# Install and export (cmake/MagcalInstall.cmake): magcal::calib, headers under include/magcal/calib.
magcal_install_library(magcal_calib calib)
