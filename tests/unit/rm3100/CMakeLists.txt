magcal_add_gtest(NAME rm3100_test SOURCES emulator_test.cpp rm3100_test.cpp LIBS magcal_rm3100 LABELS unit TIMEOUT 120)
