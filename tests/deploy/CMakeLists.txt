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

# magcal --version: the CMake project version, plus git describe in a git checkout.
if(TARGET magcal)
  add_test(NAME magcal_version COMMAND magcal --version)
  set_tests_properties(magcal_version PROPERTIES LABELS "unit"
    PASS_REGULAR_EXPRESSION "^magcal ${PROJECT_VERSION}( \\(git [0-9a-z.-]+\\))?\n$")
endif()
if(TARGET magcald)
  add_test(NAME magcald_version COMMAND magcald --version)
  set_tests_properties(magcald_version PROPERTIES LABELS "unit"
    PASS_REGULAR_EXPRESSION "^magcald ${PROJECT_VERSION}( \\(git [0-9a-z.-]+\\))?\n$")
endif()
# The generated man pages exist, document what --help cannot (exit codes, files), and point at
# no file the packages do not install (a source tree, a README, a design document).
if(TARGET magcal_man)
  add_test(NAME man_pages_check
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_man_pages.sh ${PROJECT_BINARY_DIR}/man)
  set_tests_properties(man_pages_check PROPERTIES LABELS "unit")
endif()
