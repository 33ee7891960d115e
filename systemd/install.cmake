# Install rules for the systemd units and the default configuration (included by
# systemd/CMakeLists.txt). The units are configured with the install paths, so ExecStart and the
# config paths always match CMAKE_INSTALL_PREFIX. Units go to <prefix>/lib/systemd/system, the
# configuration to <sysconfdir>/magcald (ConfigurationDirectory=magcald).
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/magcald.service.in
               ${CMAKE_CURRENT_BINARY_DIR}/magcald.service @ONLY)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/iox-roudi.service.in
               ${CMAKE_CURRENT_BINARY_DIR}/iox-roudi.service @ONLY)
set(MAGCAL_UNIT_FILE ${CMAKE_CURRENT_BINARY_DIR}/magcald.service
    CACHE INTERNAL "configured magcald.service (checked by tests/integration/daemon)")
set(MAGCAL_ROUDI_UNIT_FILE ${CMAKE_CURRENT_BINARY_DIR}/iox-roudi.service
    CACHE INTERNAL "configured iox-roudi.service")

install(FILES ${CMAKE_CURRENT_BINARY_DIR}/magcald.service
              ${CMAKE_CURRENT_BINARY_DIR}/iox-roudi.service
        DESTINATION lib/systemd/system)

# Configuration: ours (magcald.toml) and, when present, the DDS layer's files.
set(_magcal_configs ${CMAKE_CURRENT_SOURCE_DIR}/magcald.toml)
foreach(_f cyclonedds.xml cyclonedds-shm.xml roudi.toml)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_f})
    list(APPEND _magcal_configs ${CMAKE_CURRENT_SOURCE_DIR}/${_f})
  endif()
endforeach()
install(FILES ${_magcal_configs} DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/magcald
        PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ)
