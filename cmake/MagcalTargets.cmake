# Helpers shared by every CMakeLists in the tree.

# magcal_warnings(TARGET): the warning set for magcal's own code; -Werror with MAGCAL_WERROR.
function(magcal_warnings target)
  target_compile_options(${target} PRIVATE
    $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast
      -Wcast-align -Woverloaded-virtual -Wdouble-promotion -Wformat=2
      -Wimplicit-fallthrough -Wmisleading-indentation -Wduplicated-cond -Wlogical-op>)
  if(MAGCAL_WERROR)
    target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Werror>)
  endif()
endfunction()

# magcal_add_subdirectories(a b c): add the listed sub-directories that have a CMakeLists.txt,
# so a module can be added without editing its parent.
macro(magcal_add_subdirectories)
  foreach(_sub ${ARGN})
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_sub}/CMakeLists.txt)
      add_subdirectory(${_sub})
    endif()
  endforeach()
endmacro()

# magcal_add_gtest(NAME n SOURCES ... LIBS ... [LABELS ...] [TIMEOUT s] [RESOURCE_LOCK name])
# One GoogleTest executable; every TEST becomes a ctest test (discovered before the run).
# Tests that start, stop or depend on the absence of a machine-wide service (iox-roudi) share
# RESOURCE_LOCK "roudi", so ctest never runs two of them at once.
function(magcal_add_gtest)
  cmake_parse_arguments(T "" "NAME;TIMEOUT;RESOURCE_LOCK" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 300)
  endif()
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_definitions(${T_NAME} PRIVATE
    MAGCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}" MAGCAL_BINARY_DIR="${PROJECT_BINARY_DIR}")
  magcal_warnings(${T_NAME})
  set(_props LABELS "${T_LABELS}" TIMEOUT ${T_TIMEOUT})
  if(T_RESOURCE_LOCK)
    list(APPEND _props RESOURCE_LOCK ${T_RESOURCE_LOCK})
  endif()
  # NO_PRETTY_VALUES: a parameterised test is named by its index or its name generator's name,
  # not by the printed parameter (a struct prints as its bytes, pointers included, so the name
  # would change from build to build; a string may hold ';', which CMake splits lists on).
  gtest_discover_tests(${T_NAME} TEST_PREFIX "${T_NAME}." DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
                       NO_PRETTY_VALUES PROPERTIES ${_props})
endfunction()

# magcal_add_benchmark(NAME n SOURCES ... LIBS ...): a Google Benchmark program, run by
# tools/bench.sh (never by ctest: timings are not tests).
function(magcal_add_benchmark)
  cmake_parse_arguments(B "" "NAME" "SOURCES;LIBS" ${ARGN})
  if(NOT MAGCAL_BUILD_BENCHMARKS)
    return()
  endif()
  add_executable(${B_NAME} ${B_SOURCES})
  target_link_libraries(${B_NAME} PRIVATE ${B_LIBS} benchmark::benchmark)
  target_compile_definitions(${B_NAME} PRIVATE
    MAGCAL_SOURCE_DIR="${PROJECT_SOURCE_DIR}" MAGCAL_BINARY_DIR="${PROJECT_BINARY_DIR}")
  set_target_properties(${B_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
  magcal_warnings(${B_NAME})
endfunction()
