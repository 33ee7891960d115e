# tests/fuzz: libFuzzer harnesses of every parser that takes outside input (README.md).
#
# Every harness is one LLVMFuzzerTestOneInput. In every test build it is also linked with
# replay_main.cpp into fuzz_NAME_replay, and ctest's fuzz_regression_NAME feeds it the seed
# corpus (corpus/NAME) and every input a fuzzer or probe ever found (regressions/NAME): a plain,
# deterministic regression test with the normal compiler. With MAGCAL_FUZZ_ENGINE=ON (clang,
# tools/fuzz.sh, preset "fuzz") the same sources also link against libFuzzer as fuzz_NAME.

option(MAGCAL_FUZZ_ENGINE "Also build the libFuzzer binaries fuzz_NAME (clang only)" OFF)

set(_fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR})

# magcal_add_fuzzer(NAME n SOURCES ... LIBS ... [INCLUDES ...])
function(magcal_add_fuzzer)
  cmake_parse_arguments(F "" "NAME" "SOURCES;LIBS;INCLUDES" ${ARGN})
  foreach(_lib IN LISTS F_LIBS)
    if(_lib MATCHES "^magcal_" AND NOT TARGET ${_lib})
      message(STATUS "fuzz: ${F_NAME} not built (no target ${_lib})")
      return()
    endif()
  endforeach()
  set(_targets fuzz_${F_NAME}_replay)
  add_executable(fuzz_${F_NAME}_replay ${F_SOURCES} ${_fuzz_dir}/replay_main.cpp)
  if(MAGCAL_FUZZ_ENGINE)
    add_executable(fuzz_${F_NAME} ${F_SOURCES})
    target_compile_options(fuzz_${F_NAME} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${F_NAME} PRIVATE -fsanitize=fuzzer)
    list(APPEND _targets fuzz_${F_NAME})
  endif()
  foreach(_t IN LISTS _targets)
    target_link_libraries(${_t} PRIVATE ${F_LIBS})
    target_include_directories(${_t} PRIVATE ${_fuzz_dir} ${F_INCLUDES})
    magcal_warnings(${_t})
    set_target_properties(${_t} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  endforeach()
  add_test(NAME fuzz_regression_${F_NAME}
           COMMAND fuzz_${F_NAME}_replay ${_fuzz_dir}/corpus/${F_NAME}
                   --optional ${_fuzz_dir}/regressions/${F_NAME})
  set_tests_properties(fuzz_regression_${F_NAME} PROPERTIES LABELS "fuzz" TIMEOUT 300)
endfunction()

magcal_add_fuzzer(NAME telemetry_csv SOURCES fuzz_telemetry_csv.cpp LIBS magcal_telemetry)
magcal_add_fuzzer(NAME iso8601 SOURCES fuzz_iso8601.cpp LIBS magcal_core)
magcal_add_fuzzer(NAME daemon_config SOURCES fuzz_daemon_config.cpp LIBS magcal_daemon_core)
magcal_add_fuzzer(NAME coefficient_import SOURCES fuzz_coefficient_import.cpp
                  LIBS magcal_field)
magcal_add_fuzzer(NAME wmm_reader SOURCES fuzz_wmm_reader.cpp LIBS magcal_field)
magcal_add_fuzzer(NAME param_set_file
                  SOURCES fuzz_param_set_file.cpp ${PROJECT_SOURCE_DIR}/tools/magcal/param_set_file.cpp
                          ${PROJECT_SOURCE_DIR}/tools/magcal/dds_cli.cpp
                  LIBS magcal_dds magcal_calib CLI11::CLI11 nlohmann_json::nlohmann_json
                  INCLUDES ${PROJECT_SOURCE_DIR}/tools/magcal)
magcal_add_fuzzer(NAME state_store SOURCES fuzz_state_store.cpp LIBS magcal_daemon_io)
magcal_add_fuzzer(NAME estimator_blob SOURCES fuzz_estimator_blob.cpp LIBS magcal_daemon_core)
magcal_add_fuzzer(NAME policy_command SOURCES fuzz_policy_command.cpp
                  LIBS magcal_daemon_runtime)

# The findings of the outside probe and of these fuzzers that need the real programs (exit
# codes, messages, bounded reads of devices): findings_test.cpp.
if(TARGET magcal)
  magcal_add_gtest(NAME fuzz_findings_test SOURCES findings_test.cpp
                   LIBS magcal_field nlohmann_json::nlohmann_json LABELS "fuzz" TIMEOUT 120)
  target_compile_definitions(fuzz_findings_test PRIVATE MAGCAL_CLI="$<TARGET_FILE:magcal>")
  add_dependencies(fuzz_findings_test magcal)
endif()

# The binary seeds (state files, estimator blobs) from the daemon's encoders:
# `build/dev/fuzz/fuzz_make_seeds tests/fuzz/corpus` (README.md). Not a test.
if(TARGET magcal_daemon_io)
  add_executable(fuzz_make_seeds make_seeds.cpp)
  target_link_libraries(fuzz_make_seeds PRIVATE magcal_daemon_io)
  target_include_directories(fuzz_make_seeds PRIVATE ${_fuzz_dir})
  magcal_warnings(fuzz_make_seeds)
  set_target_properties(fuzz_make_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
endif()
