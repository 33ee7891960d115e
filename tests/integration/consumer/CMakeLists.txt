# The CMake package (find_package(magcal CONFIG)) and magcal.pc, tested as a ground simulator
# uses them: install components dev + data into a temporary prefix, build project/ against it,
# evaluate the field at a NOAA test point.
add_test(NAME consumer_find_package
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/consumer_test.sh ${PROJECT_BINARY_DIR}
                 ${CMAKE_CURRENT_SOURCE_DIR}/project)
set_tests_properties(consumer_find_package PROPERTIES LABELS "integration" TIMEOUT 600)
