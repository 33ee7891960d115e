# magcal_rm3100: RM3100 register map, device logic and register-level emulator (drivers/README.md).
add_library(magcal_rm3100 STATIC rm3100.cpp rm3100_emulator.cpp emulator_monotonic_line.cpp)
target_include_directories(magcal_rm3100 PUBLIC ${PROJECT_SOURCE_DIR}/drivers)
target_link_libraries(magcal_rm3100 PUBLIC magcal_core magcal_bus)
magcal_warnings(magcal_rm3100)
