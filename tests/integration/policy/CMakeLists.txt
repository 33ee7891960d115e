# Acceptance of the online calibration operations: magcald in simulation as a child
# process, `magcal command` as separate processes, this test as a DDS observer. Domains 212..229.
# RESOURCE_LOCK roudi: magcald uses shared memory when a RouDi is up, so these must not run while
# another test starts or stops RouDi (as the daemon e2e tests).
if(TARGET magcald AND TARGET magcal AND TARGET magcal_dds)
  magcal_add_gtest(NAME policy_e2e_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/policy_e2e_test.cpp
                   LIBS magcal_dds nlohmann_json::nlohmann_json magcal_test_support
                   LABELS integration TIMEOUT 120 RESOURCE_LOCK roudi)
  target_compile_definitions(policy_e2e_test PRIVATE MAGCALD_PATH="$<TARGET_FILE:magcald>"
                             MAGCAL_CLI_PATH="$<TARGET_FILE:magcal>")
  add_dependencies(policy_e2e_test magcald magcal)
endif()

# SET files for `magcal command` (tools/magcal/param_set_file.cpp): every accepted shape and the
# error messages; no DDS, no daemon.
if(TARGET magcal_dds AND TARGET magcal_calib)
  magcal_add_gtest(NAME policy_param_set_file_test
                   SOURCES ${CMAKE_CURRENT_LIST_DIR}/param_set_file_test.cpp
                           ${PROJECT_SOURCE_DIR}/tools/magcal/param_set_file.cpp
                           ${PROJECT_SOURCE_DIR}/tools/magcal/dds_cli.cpp
                   LIBS magcal_dds magcal_calib CLI11::CLI11 nlohmann_json::nlohmann_json
                   LABELS integration TIMEOUT 30)
  target_include_directories(policy_param_set_file_test PRIVATE ${PROJECT_SOURCE_DIR}/tools/magcal)
endif()
