# DDS integration tests: loopback, isolated domain ids (150..199), bounded time.
magcal_add_gtest(NAME dds_integration_test
  SOURCES dds_types_test.cpp dds_transport_test.cpp dds_security_test.cpp dds_netns_test.cpp
  LIBS magcal_dds
  LABELS integration
  TIMEOUT 60)
