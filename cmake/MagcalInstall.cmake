# Install and export rules for the pure libraries (the CMake package `magcal` for ground
# simulators: find_package(magcal CONFIG) -> magcal::core, magcal::geo, magcal::field,
# magcal::calib, magcal::sim, magcal::telemetry; plus magcal.pc).
#
# Install components (tools/package.sh maps them to Debian packages):
#   magcald   the daemon, its units, configuration and system integration files
#   tools     the magcal CLI
#   data      the WMM/IGRF models and simulation scenarios (share/magcal)
#   dev       static libraries, headers under include/magcal/, CMake package, magcal.pc
#   man       the manual pages

set(MAGCAL_CMAKE_PACKAGE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/magcal)

# magcal_install_library(TARGET EXPORT_NAME): the in-tree alias magcal::EXPORT_NAME, the library
# and its headers (lib/<dir>/*.hpp -> include/magcal/<dir>/) in the export set magcalTargets.
# Consumers include headers the way the tree does ("field/reference_field.hpp"), so the install
# interface include directory is include/magcal, and the build interface stays lib/.
function(magcal_install_library target export_name)
  add_library(magcal::${export_name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${export_name})
  # The library's own CMakeLists states the source-tree include directory plainly; an exported
  # target must not carry a source path, so restate it as build interface only.
  set_property(TARGET ${target} PROPERTY INTERFACE_INCLUDE_DIRECTORIES
               $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/lib>)
  install(TARGETS ${target} EXPORT magcalTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
          INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/magcal)
  file(RELATIVE_PATH _dir ${PROJECT_SOURCE_DIR}/lib ${CMAKE_CURRENT_SOURCE_DIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/magcal/${_dir}
          COMPONENT dev FILES_MATCHING PATTERN "*.hpp")
  set_property(GLOBAL APPEND PROPERTY MAGCAL_INSTALLED_LIBRARIES ${target})
endfunction()

# magcal_install_package(): the export set, magcalConfig.cmake (+ version) and magcal.pc.
# Called once from the top-level CMakeLists after every library is defined.
function(magcal_install_package)
  include(CMakePackageConfigHelpers)
  install(EXPORT magcalTargets NAMESPACE magcal:: DESTINATION ${MAGCAL_CMAKE_PACKAGE_DIR}
          COMPONENT dev)
  set(MAGCAL_DATA_INSTALL_DIR ${CMAKE_INSTALL_DATADIR}/magcal)
  configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/magcalConfig.cmake.in
                                ${PROJECT_BINARY_DIR}/magcalConfig.cmake
                                INSTALL_DESTINATION ${MAGCAL_CMAKE_PACKAGE_DIR}
                                PATH_VARS MAGCAL_DATA_INSTALL_DIR)
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/magcalConfigVersion.cmake
                                   VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
  install(FILES ${PROJECT_BINARY_DIR}/magcalConfig.cmake
                ${PROJECT_BINARY_DIR}/magcalConfigVersion.cmake
          DESTINATION ${MAGCAL_CMAKE_PACKAGE_DIR} COMPONENT dev)

  # magcal.pc: the libraries are static, so their dependencies are public Requires and the
  # link order is dependants first. prefix is relative to the .pc file, so a tree installed with
  # `cmake --install --prefix P` is usable where it lies.
  file(RELATIVE_PATH MAGCAL_PC_PREFIX_FROM_PCFILEDIR
       ${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_LIBDIR}/pkgconfig ${CMAKE_INSTALL_PREFIX})
  string(REGEX REPLACE "/$" "" MAGCAL_PC_PREFIX_FROM_PCFILEDIR "${MAGCAL_PC_PREFIX_FROM_PCFILEDIR}")
  get_property(_libs GLOBAL PROPERTY MAGCAL_INSTALLED_LIBRARIES)
  set(MAGCAL_PC_LIBS "")
  foreach(_l magcal_sim magcal_field magcal_calib magcal_telemetry magcal_geo magcal_core)
    if(_l IN_LIST _libs)
      string(APPEND MAGCAL_PC_LIBS " -l${_l}")
    endif()
  endforeach()
  configure_file(${PROJECT_SOURCE_DIR}/cmake/magcal.pc.in ${PROJECT_BINARY_DIR}/magcal.pc @ONLY)
  install(FILES ${PROJECT_BINARY_DIR}/magcal.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig
          COMPONENT dev)
endfunction()
