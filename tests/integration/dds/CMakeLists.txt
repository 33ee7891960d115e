# DDS integration tests: loopback, isolated domain ids (150..199), bounded time.
magcal_add_gtest(NAME dds_integration_test
  SOURCES dds_types_test.cpp dds_transport_test.cpp dds_security_test.cpp dds_netns_test.cpp
          dds_roudi_race_test.cpp
  LIBS magcal_dds
  LABELS integration
  TIMEOUT 60
  RESOURCE_LOCK roudi)

# The CLI sub-commands (tools/magcal/cmd_echo|params|command.cpp) against a fake daemon.
if(TARGET magcal)
  magcal_add_gtest(NAME dds_cli_test
    SOURCES dds_cli_test.cpp
    LIBS magcal_dds
    LABELS integration
    TIMEOUT 60)
  add_dependencies(dds_cli_test magcal)
endif()

# Cross-vendor interop (Fast DDS subscriber): its own folder; added from here because the parent
# tests/integration/CMakeLists.txt does not list it yet.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/../interop/CMakeLists.txt)
  add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../interop ${CMAKE_CURRENT_BINARY_DIR}/interop)
endif()
