magcal_add_gtest(NAME telemetry_csv_test SOURCES telemetry_csv_test.cpp LIBS magcal_telemetry
                 LABELS unit)
