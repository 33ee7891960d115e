# Libraries used by the CLI that do I/O and so cannot live in lib/ (e.g. replay: files, plots).
magcal_add_subdirectories(replay)

# magcal: the ground CLI. Sub-commands are tools/magcal/cmd_*.cpp and register themselves.
file(GLOB MAGCAL_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/magcal/*.cpp)
add_executable(magcal ${MAGCAL_CLI_SOURCES})
target_compile_definitions(magcal PRIVATE MAGCAL_VERSION="${PROJECT_VERSION}")
# The data directories go to the one file that searches them, so the others compile identically
# in every build tree (ccache hits across checkouts and the package build).
set_property(SOURCE magcal/cmd_simulate.cpp APPEND PROPERTY COMPILE_DEFINITIONS
  MAGCAL_SOURCE_DATA_DIR="${MAGCAL_SOURCE_DATA_DIR}" MAGCAL_INSTALL_DATA_DIR="${MAGCAL_INSTALL_DATA_DIR}")
target_link_libraries(magcal PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json)
# Link whichever project libraries exist; each module adds itself under lib/, drivers/, daemon/.
foreach(_lib magcal_core magcal_geo magcal_field magcal_calib magcal_sim magcal_telemetry
             magcal_bus magcal_rm3100 magcal_dds magcal_idl magcal_replay)
  if(TARGET ${_lib})
    target_link_libraries(magcal PRIVATE ${_lib})
  endif()
endforeach()
magcal_warnings(magcal)
install(TARGETS magcal RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
