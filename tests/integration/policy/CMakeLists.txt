# Issue 8, operator side: `magcal command` and the acceptance tests of the online policy.
# SET files for `magcal command` (tools/magcal/param_set_file.cpp): every accepted shape and the
# error messages; no DDS, no daemon.
if(TARGET magcal_dds AND TARGET magcal_calib)
  magcal_add_gtest(NAME policy_param_set_file_test
                   SOURCES ${CMAKE_CURRENT_LIST_DIR}/param_set_file_test.cpp ${PROJECT_SOURCE_DIR}/tools/magcal/param_set_file.cpp
                           ${PROJECT_SOURCE_DIR}/tools/magcal/dds_cli.cpp
                   LIBS magcal_dds magcal_calib CLI11::CLI11 nlohmann_json::nlohmann_json
                   LABELS integration TIMEOUT 30)
  target_include_directories(policy_param_set_file_test PRIVATE ${PROJECT_SOURCE_DIR}/tools/magcal)
endif()
