# magcal_geo: position frames (GCRS/EME2000/TEME -> ITRS via ERFA, ITRS <-> WGS84 geodetic via
# GeographicLib) and the cached per-sample transformer. Pure.
file(GLOB MAGCAL_GEO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(magcal_geo STATIC ${MAGCAL_GEO_SOURCES})
target_include_directories(magcal_geo PUBLIC ${PROJECT_SOURCE_DIR}/lib)
target_link_libraries(magcal_geo PUBLIC magcal_core Eigen3::Eigen
                      PRIVATE PkgConfig::GeographicLib PkgConfig::Erfa)
magcal_warnings(magcal_geo)

# Install and export (cmake/MagcalInstall.cmake): magcal::geo, headers under include/magcal/geo.
magcal_install_library(magcal_geo geo)
