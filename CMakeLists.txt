cmake_minimum_required(VERSION 3.25)
project(magcal VERSION 0.1.0 LANGUAGES C CXX)   # C: idlc emits C11 (platform-notes §0.5)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_C_STANDARD 11)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(MAGCAL_WERROR "Treat warnings as errors on magcal's own targets" OFF)
option(MAGCAL_BUILD_TESTS "Build unit, integration and fuzz tests" ON)
option(MAGCAL_BUILD_BENCHMARKS "Build Google Benchmark programs under tests/bench" ON)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(MagcalDependencies)
include(MagcalTargets)
include(MagcalInstall)
include(MagcalVersion)

# Where the WMM data lives: the installed data directory, and the source tree, which only a
# program running from this build tree searches (lib/field/model_catalogue.hpp "Search order").
set(MAGCAL_SOURCE_DATA_DIR ${PROJECT_SOURCE_DIR}/data)
set(MAGCAL_INSTALL_DATA_DIR ${CMAKE_INSTALL_FULL_DATADIR}/magcal)

# Dependency direction (design.md): lib -> drivers -> idl -> daemon -> tools. Each layer's
# CMakeLists adds the sub-modules that exist.
add_subdirectory(lib)
add_subdirectory(drivers)
add_subdirectory(idl)
add_subdirectory(daemon)
add_subdirectory(tools)
add_subdirectory(systemd)
add_subdirectory(man)

# magcal --version: the project version plus git describe (cmake/MagcalVersion.cmake);
# magcal doctor reads magcald.toml (toml++) from the installed configuration directory.
if(TARGET magcal)
  target_link_libraries(magcal PRIVATE magcal_version tomlplusplus::tomlplusplus)
  target_compile_definitions(magcal PRIVATE
    MAGCAL_DOCTOR_CONFIG_DIR="${CMAKE_INSTALL_FULL_SYSCONFDIR}/magcald")
endif()

install(DIRECTORY data/wmm DESTINATION ${CMAKE_INSTALL_DATADIR}/magcal COMPONENT data
        FILES_MATCHING PATTERN "*.wmm" PATTERN "*.wmm.cof" PATTERN "*.COF" PATTERN "*.SHC"
                       PATTERN "README.md" PATTERN "SHA256SUMS")
if(EXISTS ${PROJECT_SOURCE_DIR}/data/scenarios)
  install(DIRECTORY data/scenarios DESTINATION ${CMAKE_INSTALL_DATADIR}/magcal COMPONENT data)
endif()

# find_package(magcal CONFIG) and magcal.pc for ground simulators (cmake/MagcalInstall.cmake).
magcal_install_package()

if(MAGCAL_BUILD_TESTS)
  enable_testing()
endif()
if(MAGCAL_BUILD_TESTS OR MAGCAL_BUILD_BENCHMARKS)
  add_subdirectory(tests)
endif()
# Packaging tests: the consumer build against an installed tree, and the deployment test on a
# booted Debian 12 root (label deploy).
if(MAGCAL_BUILD_TESTS)
  add_subdirectory(tests/integration/consumer ${PROJECT_BINARY_DIR}/tests/integration/consumer)
  add_subdirectory(tests/deploy ${PROJECT_BINARY_DIR}/tests/deploy)
endif()
