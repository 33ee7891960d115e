magcal_add_gtest(NAME bus_test SOURCES bus_test.cpp LIBS magcal_bus LABELS unit TIMEOUT 60)
