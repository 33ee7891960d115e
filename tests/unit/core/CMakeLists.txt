magcal_add_gtest(NAME core_result_test SOURCES result_test.cpp LIBS magcal_core LABELS unit)
magcal_add_gtest(NAME core_time_test SOURCES time_test.cpp LIBS magcal_core LABELS unit)
magcal_add_gtest(NAME core_text_test SOURCES text_test.cpp LIBS magcal_core LABELS unit)
