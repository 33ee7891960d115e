# magcal_bus: SPI and DRDY interfaces, Linux spidev and libgpiod 1.6 adapters (drivers/README.md).
add_library(magcal_bus STATIC bus_error.cpp linux_spidev.cpp linux_gpiod.cpp)
target_include_directories(magcal_bus PUBLIC ${PROJECT_SOURCE_DIR}/drivers)
target_link_libraries(magcal_bus PUBLIC magcal_core PRIVATE PkgConfig::Gpiod)
magcal_warnings(magcal_bus)
