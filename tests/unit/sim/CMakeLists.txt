magcal_add_gtest(NAME sim_test SOURCES sim_test.cpp LIBS magcal_sim magcal_geo LABELS unit)
