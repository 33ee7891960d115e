magcal_add_gtest(NAME sim_test SOURCES sim_test.cpp LIBS magcal_sim magcal_geo LABELS unit)
if(TARGET magcal_field AND TARGET magcal_telemetry)
  magcal_add_gtest(NAME sim_field_test SOURCES sim_field_test.cpp
                   LIBS magcal_sim magcal_field magcal_telemetry magcal_geo LABELS unit)
endif()
# Scenario events (offset step/drift, gain step) and the estimation acceptance on the shipped
# step-change and drift scenarios: EKF, change detector, segmentation (lib/calib).
magcal_add_gtest(NAME sim_events_test SOURCES sim_events_test.cpp
                 LIBS magcal_sim magcal_calib magcal_geo LABELS unit)
