# magcal_core: result/error types, units, time scales. Pure.
file(GLOB MAGCAL_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(MAGCAL_CORE_SOURCES)
  add_library(magcal_core STATIC ${MAGCAL_CORE_SOURCES})
  target_include_directories(magcal_core PUBLIC ${PROJECT_SOURCE_DIR}/lib)
  target_link_libraries(magcal_core PUBLIC tl::expected PRIVATE PkgConfig::Erfa)
  magcal_warnings(magcal_core)
else()
  add_library(magcal_core INTERFACE)
  target_include_directories(magcal_core INTERFACE ${PROJECT_SOURCE_DIR}/lib)
  target_link_libraries(magcal_core INTERFACE tl::expected)
endif()

# Install and export (cmake/MagcalInstall.cmake): magcal::core, headers under include/magcal/core.
magcal_install_library(magcal_core core)
