magcal_add_gtest(NAME calib_test
  SOURCES estimators_test.cpp montecarlo_test.cpp sgd_paper_test.cpp
  LIBS magcal_calib LABELS unit)
