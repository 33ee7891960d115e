# magcal_version: an INTERFACE target whose generated header magcal_version.hpp defines
# MAGCAL_VERSION_STRING, e.g. "0.1.0" or "0.1.0 (git 9decf80-dirty)". The header is rewritten at
# every build (only when its text changes), so the git part follows commits without a reconfigure;
# a tree without .git or without git (a source tarball, a package build) gets the CMake project
# version alone.
set(MAGCAL_VERSION_HEADER_DIR ${PROJECT_BINARY_DIR}/generated/version)
find_package(Git QUIET)
add_custom_target(magcal_version_header
  COMMAND ${CMAKE_COMMAND} -DMAGCAL_PROJECT_VERSION=${PROJECT_VERSION}
          -DMAGCAL_SOURCE_DIR=${PROJECT_SOURCE_DIR} -DMAGCAL_GIT=${GIT_EXECUTABLE}
          -DMAGCAL_OUT=${MAGCAL_VERSION_HEADER_DIR}/magcal_version.hpp
          -P ${PROJECT_SOURCE_DIR}/cmake/MagcalVersionHeader.cmake
  BYPRODUCTS ${MAGCAL_VERSION_HEADER_DIR}/magcal_version.hpp
  COMMENT "magcal version header"
  VERBATIM)
add_library(magcal_version INTERFACE)
target_include_directories(magcal_version INTERFACE ${MAGCAL_VERSION_HEADER_DIR})
add_dependencies(magcal_version magcal_version_header)
