# Install rules for the systemd units, the configuration and the system integration files
# (sysusers.d, tmpfiles.d, udev), included by systemd/CMakeLists.txt. The units are configured
# with the install paths, so ExecStart and the config paths always match the install.
#
# Configuration goes to the ABSOLUTE ${CMAKE_INSTALL_FULL_SYSCONFDIR}/magcald: GNUInstallDirs
# makes that /etc for the prefix /usr (and <prefix>/etc otherwise), which is where the unit's
# ConfigurationDirectory= and --config point; the relative SYSCONFDIR would give /usr/etc.
# The system directories default to the prefix and are set to Debian's by debian/rules.
set(MAGCAL_SYSTEMD_UNIT_DIR "${CMAKE_INSTALL_PREFIX}/lib/systemd/system"
    CACHE PATH "where magcald.service and iox-roudi.service are installed")
set(MAGCAL_SYSUSERS_DIR "${CMAKE_INSTALL_PREFIX}/lib/sysusers.d"
    CACHE PATH "where the sysusers.d file (user magcald, groups spi gpio iceoryx) is installed")
set(MAGCAL_TMPFILES_DIR "${CMAKE_INSTALL_PREFIX}/lib/tmpfiles.d"
    CACHE PATH "where the tmpfiles.d file (/var/lib/magcald) is installed")
set(MAGCAL_UDEV_RULES_DIR "${CMAKE_INSTALL_PREFIX}/lib/udev/rules.d"
    CACHE PATH "where the udev rules (spidev* -> spi, gpiochip* -> gpio) are installed")
set(MAGCAL_CONFIG_DIR "${CMAKE_INSTALL_FULL_SYSCONFDIR}/magcald")
set(MAGCAL_DEFAULT_FILE "${CMAKE_INSTALL_FULL_SYSCONFDIR}/default/magcald")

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
        DESTINATION ${MAGCAL_SYSTEMD_UNIT_DIR} COMPONENT magcald)
install(FILES magcald.sysusers DESTINATION ${MAGCAL_SYSUSERS_DIR} RENAME magcald.conf
        COMPONENT magcald)
install(FILES magcald.tmpfiles DESTINATION ${MAGCAL_TMPFILES_DIR} RENAME magcald.conf
        COMPONENT magcald)
install(FILES 60-magcald.rules DESTINATION ${MAGCAL_UDEV_RULES_DIR} COMPONENT magcald)

# Configuration: the flight configuration (magcald.toml), the explicit simulation configuration
# (magcald-sim.toml) and the DDS layer's files. Debian marks all of them conffiles.
set(_magcal_configs)
foreach(_f magcald.toml magcald-sim.toml cyclonedds.xml cyclonedds-shm.xml roudi.toml)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_f})
    list(APPEND _magcal_configs ${CMAKE_CURRENT_SOURCE_DIR}/${_f})
  endif()
endforeach()
install(FILES ${_magcal_configs} DESTINATION ${MAGCAL_CONFIG_DIR}
        PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ COMPONENT magcald)
# DDS Security templates, where cyclonedds-security.xml expects them (file:/etc/magcald/sec/).
# The operator adds the CA, certificates, key and signed .p7s files beside them.
file(GLOB _magcal_security ${CMAKE_CURRENT_SOURCE_DIR}/security/*.xml)
install(FILES ${_magcal_security} DESTINATION ${MAGCAL_CONFIG_DIR}/sec
        PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ COMPONENT magcald)
