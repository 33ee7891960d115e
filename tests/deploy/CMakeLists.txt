# Deployment: the verdicts of `magcal doctor` from injected facts (unit), and the Debian packages
# installed and run on a booted Debian 12 root (deploy_test.sh, label deploy: root, debootstrap
# and systemd-nspawn; it skips with the reason without them).
magcal_add_gtest(NAME doctor_checks_test
                 SOURCES doctor_checks_test.cpp ${PROJECT_SOURCE_DIR}/tools/magcal/doctor_checks.cpp
                 LABELS unit)
target_include_directories(doctor_checks_test PRIVATE ${PROJECT_SOURCE_DIR}/tools/magcal)

add_test(NAME deploy_nspawn COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/deploy_test.sh ${PROJECT_SOURCE_DIR})
# One container per root at a time (platform-notes 5b), and it builds the packages.
set_tests_properties(deploy_nspawn PROPERTIES LABELS "deploy" TIMEOUT 3000 SKIP_RETURN_CODE 77
                     RESOURCE_LOCK magcal_deploy_root)
