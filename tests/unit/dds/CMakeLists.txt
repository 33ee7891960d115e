magcal_add_gtest(NAME dds_unit_test
  SOURCES dds_config_test.cpp
  LIBS magcal_dds
  LABELS unit)
