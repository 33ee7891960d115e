# magcal_sim: orbit, attitude, environment and sensor truth models, scenario parsing. Pure.
add_library(magcal_sim STATIC orbit.cpp environment.cpp scenario.cpp simulator.cpp)
target_include_directories(magcal_sim PUBLIC ${PROJECT_SOURCE_DIR}/lib)
target_link_libraries(magcal_sim PUBLIC magcal_core magcal_geo Eigen3::Eigen
                      PRIVATE PkgConfig::Erfa tomlplusplus::tomlplusplus)
# The truth field from lib/field models (sim/truth_field.hpp), when lib/field is in the build.
if(TARGET magcal_field)
  target_sources(magcal_sim PRIVATE truth_field.cpp)
  target_link_libraries(magcal_sim PUBLIC magcal_field)
  target_compile_definitions(magcal_sim PUBLIC MAGCAL_SIM_HAS_FIELD=1)
endif()
magcal_warnings(magcal_sim)

# Install and export (cmake/MagcalInstall.cmake): magcal::sim, headers under include/magcal/sim.
magcal_install_library(magcal_sim sim)
